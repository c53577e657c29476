"""The excitation program: rest-to-rest G0/G1 moves between points of the workspace, chosen
among random candidates by the condition number of the regressor along the planner's own
trajectory (og-sim, plant = model), pre-checked by og-firmware --check."""

from __future__ import annotations

import math
import os
import re
import shutil
import subprocess
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import numpy.typing as npt

from ogtool.errors import IdentificationError
from ogtool.files import write_text_atomic
from ogtool.identify.config import IdentConfig, read_config
from ogtool.identify.estimate import DEFAULT_REST_M_S, base_parameters
from ogtool.identify.model import kinematics, regressor

FloatArray = npt.NDArray[np.float64]
REPO = Path(__file__).resolve().parents[3]

DEFAULT_DURATION_S = 20.0
DEFAULT_CANDIDATES = 8
DEFAULT_MARGIN_M = 0.01
DEFAULT_SEED = 1
# Probability that a coordinate of a target point lies on a face of the (shrunk) cube: the
# corners are where J differs most from I (transmission factors 1/2 and 2), which separates
# the legs from the carriages and the platform.
FACE_PROBABILITY = 0.6
# Share of G1 moves, and their path speed range (m/s): slower moves for the viscous term.
FEED_SHARE = 0.4
FEED_RANGE_M_S = (0.15, 0.9)


def find_binary(name: str, explicit: str | None) -> Path:
    """explicit, else $OG_BIN/name, else build/bin/name of this repository, else PATH."""
    if explicit:
        p = Path(explicit)
        if not (p.is_file() and os.access(p, os.X_OK)):
            raise IdentificationError(f"{explicit}: no such executable ({name})")
        return p
    candidates = []
    if os.environ.get("OG_BIN"):
        candidates.append(Path(os.environ["OG_BIN"]) / name)
    candidates.append(REPO / "build" / "bin" / name)
    for p in candidates:
        if p.is_file() and os.access(p, os.X_OK):
            return p
    found = shutil.which(name)
    if found:
        return Path(found)
    where = ", ".join(str(c) for c in candidates)
    raise IdentificationError(
        f"{name} not found (looked in {where} and PATH): build it (make all), set OG_BIN or "
        f"give --{name} PATH"
    )


def igm(p: FloatArray, leg_length_m: float) -> FloatArray:
    """Joints of platform points (N, 3): q_i = p_i + sqrt(L² - |p|² + p_i²)."""
    rad = leg_length_m**2 - np.sum(p**2, axis=-1, keepdims=True) + p**2
    out: FloatArray = p + np.sqrt(np.maximum(rad, 0.0))
    return out


def _point_ok(p: FloatArray, cfg: IdentConfig, margin: float) -> bool:
    q = igm(p[None, :], cfg.leg_length_m)
    if np.any(q < cfg.q_min_m + margin) or np.any(q > cfg.q_max_m - margin):
        return False
    _, jac, _ = kinematics(q, np.zeros((1, 3)), cfg.leg_length_m)
    sv = np.linalg.svd(jac[0], compute_uv=False)
    # 5 % inside the allowed transmission factors.
    return bool(sv.min() > 1.05 * cfg.transmission_min and sv.max() < cfg.transmission_max / 1.05)


def _move_time(a: FloatArray, b: FloatArray, cfg: IdentConfig, feed_m_s: float | None) -> float:
    """The planner's time of a rest-to-rest quintic move, approximately (joint chord)."""
    dq = np.abs(igm(b[None, :], cfg.leg_length_m) - igm(a[None, :], cfg.leg_length_m))[0]
    t = max(
        float(np.max(15.0 * dq / (8.0 * cfg.qd_max_m_s))),
        float(np.sqrt(np.max(10.0 / math.sqrt(3.0) * dq / cfg.qdd_max_m_s2))),
        0.05,
    )
    if feed_m_s is not None:
        t = max(t, 15.0 * float(np.linalg.norm(b - a)) / (8.0 * feed_m_s))
    return t


def candidate_program(
    rng: np.random.Generator, cfg: IdentConfig, duration_s: float, margin_m: float
) -> tuple[str, int]:
    """A program from the isotropic pose: moves to random points of the cube shrunk by the
    margin (coordinates on its faces with FACE_PROBABILITY), G0 at the joint limits or G1 at a
    random feed, ending with G28. Returns the text and the number of moves."""
    lo, hi = cfg.workspace_min_m + margin_m, cfg.workspace_max_m - margin_m
    if not lo < hi:
        raise IdentificationError(f"--margin-m {margin_m:g}: leaves no workspace")
    lines = ["( ogtool identify excite: rest-to-rest moves for dynamic identification )", "G21 G90"]
    here = np.zeros(3)
    t = 0.0
    moves = 0
    while t < duration_s:
        for _ in range(1000):
            on_face = rng.random(3) < FACE_PROBABILITY
            p = np.where(on_face, np.where(rng.random(3) < 0.5, lo, hi), rng.uniform(lo, hi, 3))
            if np.linalg.norm(p - here) > 0.05 and _point_ok(p, cfg, 0.5 * margin_m):
                break
        else:
            raise IdentificationError("no reachable excitation point found in the workspace")
        xyz = " ".join(f"{a}{v * 1e3:.3f}" for a, v in zip("XYZ", p))
        if rng.random() < FEED_SHARE:
            v = float(rng.uniform(*FEED_RANGE_M_S))
            lines.append(f"G1 {xyz} F{v * 60000.0:.1f}")
            t += _move_time(here, p, cfg, v)
        else:
            lines.append(f"G0 {xyz}")
            t += _move_time(here, p, cfg, None)
        here = p
        moves += 1
    lines += ["G28", "M2"]
    return "\n".join(lines) + "\n", moves


@dataclass
class Evaluation:
    """A candidate run through og-sim (plant = model) on the planner's trajectory."""

    condition_number: float
    duration_s: float  # the program (og-firmware --check), else the og-sim run
    qd_peak: FloatArray
    qdd_peak: FloatArray
    rank: int


def _run(cmd: list[str]) -> subprocess.CompletedProcess[str]:
    try:
        return subprocess.run(cmd, capture_output=True, text=True, timeout=600, check=False)
    except OSError as e:
        raise IdentificationError(f"{cmd[0]}: cannot run: {e.strerror}") from e


def evaluate(program: Path, config: list[Path], og_sim: Path, workdir: Path) -> Evaluation:
    """The condition number of the column-scaled base regressor of the desired trajectory
    (q_d, q̇_d, q̈_d of og-sim's log), rows near rest removed as identify run does, decimated
    by 10. og-sim's plant is the controller's config (plant = model)."""
    log = workdir / "candidate.csv"
    cmd = [str(og_sim)]
    for c in config:
        cmd += ["--config", str(c)]
    # Only the desired trajectory is used: the plant is the base config (plant = model).
    cmd += ["--plant", str(config[0]) if config else str(REPO / "config" / "plant.ini")]
    cmd += ["--program", str(program), "--log", str(log)]
    r = _run(cmd)
    if r.returncode != 0:
        raise IdentificationError(f"og-sim refused the candidate: {r.stderr.strip()}")
    # og-sim's own log, not user input: read fast, only the desired joint columns.
    try:
        with log.open() as f:
            header = [h.strip() for h in f.readline().split(",")]
        names = [
            f"{v}{i}_d_{u}"
            for v, u in (("q", "m"), ("qd", "m_s"), ("qdd", "m_s2"))
            for i in (1, 2, 3)
        ]
        data = np.loadtxt(log, delimiter=",", skiprows=1, usecols=[header.index(c) for c in names])
    except (OSError, ValueError) as e:
        raise IdentificationError(f"{log}: cannot read og-sim's log: {e}") from e
    data = np.atleast_2d(data)

    def cols(pat: str) -> FloatArray:
        j = names.index(pat.format(1))
        out: FloatArray = data[::10, j : j + 3]
        return out

    q, qd, qdd = cols("q{}_d_m"), cols("qd{}_d_m_s"), cols("qdd{}_d_m_s2")
    cfg = read_config(config)
    w = regressor(q, qd, qdd, cfg)
    moving = np.abs(qd) >= DEFAULT_REST_M_S
    stacked = np.concatenate([w[moving[:, i], i, :] for i in range(3)])
    kept, _, norms = base_parameters(stacked, cfg)
    wb = stacked[:, kept] / norms[kept]
    sv = np.linalg.svd(wb, compute_uv=False)
    full, acc = data[:, 3:6], data[:, 6:9]
    return Evaluation(
        condition_number=float(sv[0] / sv[-1]) if sv[-1] > 0 else math.inf,
        duration_s=float(len(full) - 1) * cfg.period_s,
        qd_peak=np.max(np.abs(full), axis=0),
        qdd_peak=np.max(np.abs(acc), axis=0),
        rank=len(kept),
    )


def check_program(program: Path, config: list[Path], og_firmware: Path) -> str:
    """og-firmware --check: its report, or IdentificationError with its violations."""
    cmd = [str(og_firmware), "--check", str(program)]
    for c in config:
        cmd += ["--config", str(c)]
    r = _run(cmd)
    text = (r.stdout + r.stderr).strip()
    if r.returncode != 0:
        raise IdentificationError(f"og-firmware --check refused the program:\n{text}")
    return text


def excite(
    output: Path,
    config: list[Path],
    cfg: IdentConfig,
    *,
    seed: int = DEFAULT_SEED,
    duration_s: float = DEFAULT_DURATION_S,
    candidates: int = DEFAULT_CANDIDATES,
    margin_m: float = DEFAULT_MARGIN_M,
    og_sim: str | None = None,
    og_firmware: str | None = None,
) -> tuple[str, Evaluation]:
    """The best of `candidates` random programs, checked and written atomically; returns the
    summary text and the chosen candidate's figures."""
    if candidates < 1:
        raise IdentificationError(f"--candidates {candidates}: must be >= 1")
    if not duration_s > 0:
        raise IdentificationError(f"--duration {duration_s:g}: must be > 0")
    if not output.resolve().parent.is_dir():
        raise IdentificationError(f"-o {output}: no such folder {output.parent}")
    sim = find_binary("og-sim", og_sim)
    fw = find_binary("og-firmware", og_firmware)
    rng = np.random.default_rng(seed)
    best: tuple[float, str, Evaluation, int, str] | None = None
    errors: list[str] = []
    with tempfile.TemporaryDirectory(prefix="og-excite-") as tmp:
        work = Path(tmp)
        prog = work / "candidate.ngc"
        for _ in range(candidates):
            text, moves = candidate_program(rng, cfg, duration_s, margin_m)
            prog.write_text(text)
            try:
                ev = evaluate(prog, config, sim, work)
                check = check_program(prog, config, fw)
            except IdentificationError as e:
                errors.append(str(e))
                continue
            if best is None or ev.condition_number < best[0]:
                best = (ev.condition_number, text, ev, moves, check)
    if best is None:
        raise IdentificationError(
            f"no acceptable excitation among {candidates} candidates; the last refusal:\n"
            + errors[-1]
        )
    _, text, ev, moves, check = best
    m = re.search(r"duration ([0-9.eE+-]+) s", check)
    if m:
        ev.duration_s = float(m.group(1))
    write_text_atomic(output, text)
    out = [
        f"wrote {output}: {moves} moves and G28, duration {ev.duration_s:.3f} s "
        f"(og-firmware --check: no violation), "
        f"condition number {ev.condition_number:.4g} (best of {candidates}, seed {seed})",
        "  peak joint speed  " + "  ".join(f"{a} {v:.3f} m/s" for a, v in zip("xyz", ev.qd_peak)),
        "  peak joint accel  " + "  ".join(f"{a} {v:.2f} m/s2" for a, v in zip("xyz", ev.qdd_peak)),
    ]
    if errors:
        out.append(f"  {len(errors)} candidate(s) refused, e.g. {errors[0].splitlines()[0]}")
    return "\n".join(out), ev
