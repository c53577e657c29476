"""ogtool identify: the regressor against independent computations, a synthetic round trip, the
masses and friction of the two perturbed plants recovered end to end through og-sim, the
refusals (nothing written), the fragment written atomically and accepted by og-sim."""

from __future__ import annotations

import contextlib
import io
import json
import os
import re
import subprocess
from pathlib import Path

import numpy as np
import pytest

from ogtool.cli import main
from ogtool.identify.config import IdentConfig, read_config
from ogtool.identify.estimate import Options, Samples, identify, read_ident_log, solve
from ogtool.identify.excite import igm
from ogtool.identify.model import PARAMS, inverse_dynamics, mgd, regressor, theta_from_config
from ogtool.logcsv import read_log

REPO = Path(__file__).resolve().parents[2]
CONFIG = REPO / "config" / "orthoglide.ini"
# make test passes OG_BIN (build/bin); by hand, build/bin after make all.
_BINS = [Path(os.environ["OG_BIN"])] if os.environ.get("OG_BIN") else []
_BINS += [REPO / "build" / "bin"]
NOMINAL = read_config([CONFIG])


def binary(name: str) -> Path:
    for d in _BINS:
        if (d / name).is_file():
            return d / name
    pytest.fail(f"{name} not built (looked in {', '.join(map(str, _BINS))}): run make all")


def og_sim(program: Path, plant: Path, log: Path | None, *configs: Path) -> dict[str, object]:
    """Run og-sim (--config for each of configs, CONFIG when none); its summary JSON."""
    cmd = [str(binary("og-sim"))]
    for c in configs or (CONFIG,):
        cmd += ["--config", str(c)]
    cmd += ["--plant", str(plant), "--program", str(program)]
    if log is not None:
        cmd += ["--log", str(log)]
    r = subprocess.run(cmd, capture_output=True, text=True, check=False)
    assert r.returncode == 0, r.stderr
    summary: dict[str, object] = json.loads(r.stdout)
    return summary


def by_line(summary: dict[str, object]) -> dict[int, float]:
    """Max joint error (m) per program line of an og-sim summary."""
    lines = summary["by_line"]
    assert isinstance(lines, list)
    return {int(e["line"]): float(e["max_joint_error_m"]) for e in lines}


def plant_theta(path: Path) -> np.ndarray:
    """θ of a plant file (the same [dynamics] keys), over the nominal plant's values."""
    return theta_from_config(read_config([REPO / "config" / "plant.ini", path]))


def cols(d: dict[str, np.ndarray], pattern: str) -> np.ndarray:
    return np.stack([d[pattern.format(i)] for i in (1, 2, 3)], axis=1)


# ---------------------------------------------------------------------------------------------
# The regressor


def _lagrangian(q: np.ndarray, qd: np.ndarray, cfg: IdentConfig, h: float = 1e-6) -> float:
    """T - V from the bodies, velocities by finite differences of the MGD (no J): carriages,
    platform, legs as uniform bars T = m/6 (|a|² + a·b + |b|²)."""
    leg = cfg.leg_length_m
    p = mgd(q[None, :], leg)[0]
    pd = (mgd((q + h * qd)[None, :], leg)[0] - mgd((q - h * qd)[None, :], leg)[0]) / (2 * h)
    t = 0.5 * cfg.platform_mass_kg * pd @ pd
    g = cfg.gravity_m_s2
    v = -cfg.platform_mass_kg * g @ p
    for i in range(3):
        a = np.zeros(3)
        a[i] = qd[i]
        ci = np.zeros(3)
        ci[i] = q[i]
        mc, ml = cfg.carriage_mass_kg[i], cfg.leg_mass_kg[i]
        t += 0.5 * mc * qd[i] ** 2 + ml / 6 * (a @ a + a @ pd + pd @ pd)
        v -= mc * g @ ci + ml * g @ (ci + p) / 2
    return float(t - v)


def test_regressor_equals_lagrange_equations_of_the_body_energies() -> None:
    # Unequal masses so that an index mix-up shows; Γ = d/dt ∂L/∂q̇ - ∂L/∂q by central
    # differences along q(t) = q0 + a sin(w t), at 20 instants anywhere in the workspace.
    cfg = IdentConfig(
        carriage_mass_kg=np.array([11.0, 17.0, 23.0]),
        leg_mass_kg=np.array([2.0, 5.0, 7.0]),
        platform_mass_kg=13.0,
        viscous_n_s_m=np.zeros(3),
        coulomb_n=np.zeros(3),
    )
    theta = theta_from_config(cfg)
    rng = np.random.default_rng(3)
    q0 = igm(rng.uniform(-0.2, 0.1, (20, 3)), cfg.leg_length_m)
    amp, w = rng.uniform(0.02, 0.05, (20, 3)), rng.uniform(3, 9, (20, 3))
    # T is quadratic in q̇: a central difference of step 1 m/s is exact for ∂L/∂q̇.
    h, e, eq = 1e-4, 1.0, 1e-5
    worst = 0.0
    for k in range(20):

        def q(t: float, k: int = k) -> np.ndarray:
            return q0[k] + amp[k] * np.sin(w[k] * t)

        def qd(t: float, k: int = k) -> np.ndarray:
            return amp[k] * w[k] * np.cos(w[k] * t)

        t0 = 0.3
        qdd0 = -amp[k] * w[k] ** 2 * np.sin(w[k] * t0)

        def dl_dqd(t: float) -> np.ndarray:
            out = np.zeros(3)
            for j in range(3):
                dv = np.zeros(3)
                dv[j] = e
                out[j] = _lagrangian(q(t), qd(t) + dv, cfg) - _lagrangian(q(t), qd(t) - dv, cfg)
            return out / (2 * e)

        dl_dq = np.zeros(3)
        for j in range(3):
            dq = np.zeros(3)
            dq[j] = eq
            dl_dq[j] = _lagrangian(q(t0) + dq, qd(t0), cfg) - _lagrangian(q(t0) - dq, qd(t0), cfg)
        gamma = (dl_dqd(t0 + h) - dl_dqd(t0 - h)) / (2 * h) - dl_dq / (2 * eq)
        got = inverse_dynamics(q(t0)[None], qd(t0)[None], qdd0[None], cfg, theta)[0]
        worst = max(worst, float(np.max(np.abs(got - gamma))))
    # Measured 2e-4 N (the nested finite differences) on forces of up to ~500 N.
    assert worst < 2e-3


def test_regressor_reproduces_og_sims_applied_forces_with_the_plant_equal_to_the_model(
    tmp_path: Path,
) -> None:
    # og-sim logs the true state and the force applied over the last period (the command of
    # two rows before, exactly: the 1 permille quantum is the command's unit). Over one period
    # the mean acceleration is Δq̇ / T; at the mid-period state W θ_nominal must give that force
    # within 0.01 N (measured 5 mN: the force is constant over the period, the state is not),
    # except where an axis crosses zero velocity inside the period (Coulomb flips: ±Fs).
    log = tmp_path / "run.csv"
    og_sim(REPO / "examples" / "thesis_circle.ngc", REPO / "config" / "plant.ini", log)
    d = read_log(log, [])
    q, qd, qdd = cols(d, "q{}_m"), cols(d, "qd{}_m_s"), cols(d, "qdd{}_m_s2")
    force, cmd = cols(d, "force{}_n"), cols(d, "cmd{}_permille")
    assert np.array_equal(force[2:], 1.5 * cmd[:-2])
    qm, qdm = (q[1:] + q[:-1]) / 2, (qd[1:] + qd[:-1]) / 2
    model = inverse_dynamics(qm, qdm, qdd[1:], NOMINAL, theta_from_config(NOMINAL))
    sliding = (np.abs(qdm) > 1e-3) & (np.sign(qd[1:]) == np.sign(qd[:-1]))
    err = np.abs(model - force[1:])[sliding]
    assert sliding.sum() > 4000
    assert err.max() < 0.01
    # ... and the identification's own pipeline (filters, delay, rest removal) fits this run
    # with a residual RMS under 0.5 N per axis, a third of the force quantum (measured 0.21 /
    # 0.18 / 0.26 N: the 20 Hz filters against the rapid's and the arc's sharp force changes).
    # The thesis program is no excitation (the legs' relative std devs are 8-17 %): the
    # excitation bounds are off here.
    opts = Options(max_cond=1e9, min_rows=10, max_rel_std_pct=1e9)
    res = identify(read_ident_log(log, NOMINAL), NOMINAL, opts)
    assert max(res.residual_rms_n_ols) < 0.5


# ---------------------------------------------------------------------------------------------
# Synthetic round trip


def _write_sim_log(path: Path, q: np.ndarray, cmd: np.ndarray, period: float) -> None:
    n = q.shape[0]
    header = "t_s," + ",".join(f"q{i}_m" for i in (1, 2, 3))
    header += "," + ",".join(f"cmd{i}_permille" for i in (1, 2, 3)) + ",fault"
    rows = [header]
    for k in range(n):
        rows.append(
            f"{k * period:.6f},"
            + ",".join(f"{v:.10f}" for v in q[k])
            + ","
            + ",".join(f"{v:.4f}" for v in cmd[k])
            + ",0"
        )
    path.write_text("\n".join(rows) + "\n")


def test_identify_recovers_parameters_and_offsets_from_synthetic_forces_with_noise(
    tmp_path: Path,
) -> None:
    # q(t): sums of sines about points of the workspace, forces W θ + offsets + 1 N Gaussian
    # noise, commands shifted by the 1.5-period delay, through the log reader and the whole
    # pipeline.
    period = 1e-3
    t = np.arange(0, 20, period)
    rng = np.random.default_rng(5)
    q = np.full((t.size, 3), NOMINAL.leg_length_m)
    qd = np.zeros_like(q)
    qdd = np.zeros_like(q)
    for i in range(3):
        for amp, f in zip(rng.uniform(0.03, 0.07, 3), rng.uniform(0.3, 2.0, 3)):
            ph = rng.uniform(0, 2 * np.pi)
            w = 2 * np.pi * f
            q[:, i] += amp * np.sin(w * t + ph) - 0.04
            qd[:, i] += amp * w * np.cos(w * t + ph)
            qdd[:, i] -= amp * w**2 * np.sin(w * t + ph)
    truth = theta_from_config(NOMINAL) * rng.uniform(0.85, 1.15, len(PARAMS))
    truth[13:] = [2.0, -3.0, 5.0]
    w = regressor(q, qd, qdd, NOMINAL)
    force = np.einsum("kip,p->ki", w, truth) + rng.normal(0, 1.0, (t.size, 3))
    # The force acting at t_k is cmd of row k - 1.5: cmd_k = force(t_k + 1.5 T).
    cmd = np.stack([np.interp(t + 1.5 * period, t, force[:, i]) for i in range(3)], axis=1) / 1.5
    log = tmp_path / "synthetic.csv"
    _write_sim_log(log, q, cmd, period)
    res = identify(read_ident_log(log, NOMINAL), NOMINAL, Options())
    rel = np.abs(res.theta - truth) / np.abs(truth)
    assert all(res.identified)
    # The noise decides: every error within 4 standard deviations (measured at most 1.2)...
    z = np.abs(res.theta - truth) / res.std
    assert np.all(z < 4.0), dict(zip(PARAMS, z))
    # ... which here is: carriages and platform within 0.5 %, legs (the smallest, and near
    # J = I the least excited) within 3 %, friction within 1 %, offsets within 0.2 N.
    assert np.all(rel[[0, 1, 2, 6]] < 0.005), dict(zip(PARAMS, rel))
    assert np.all(rel[3:6] < 0.03), dict(zip(PARAMS, rel))
    assert np.all(rel[7:13] < 0.01), dict(zip(PARAMS, rel))
    assert np.all(np.abs(res.theta[13:] - truth[13:]) < 0.2)


# ---------------------------------------------------------------------------------------------
# End to end: excite, og-sim on the perturbed plants, identify


@pytest.fixture(scope="module")
def excitation(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, str]:
    folder = tmp_path_factory.mktemp("excite")
    prog = folder / "EXC.ngc"
    cmd = ["identify", "excite", "-o", str(prog), "--config", str(CONFIG), "--seed", "1"]
    cmd += ["--og-sim", str(binary("og-sim")), "--og-firmware", str(binary("og-firmware"))]
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        assert main(cmd) == 0
    return prog, out.getvalue()


def test_excite_writes_a_checked_program_inside_the_shrunk_workspace(
    excitation: tuple[Path, str],
) -> None:
    prog, out = excitation
    m = re.search(r"duration ([0-9.]+) s .*condition number ([0-9.]+)", out)
    assert m, out
    assert 15 < float(m.group(1)) < 40
    assert float(m.group(2)) < 300
    assert "peak joint speed" in out and "peak joint accel" in out
    lo, hi = (NOMINAL.workspace_min_m + 0.01) * 1e3, (NOMINAL.workspace_max_m - 0.01) * 1e3
    coords = [float(v) for v in re.findall(r"[XYZ](-?[0-9.]+)", prog.read_text())]
    assert len(coords) > 30
    assert all(lo - 1e-3 <= c <= hi + 1e-3 for c in coords)
    # G1 as well as G0 moves.
    text = prog.read_text()
    assert "G0 " in text and "G1 " in text
    r = subprocess.run(
        [str(binary("og-firmware")), "--check", str(prog), "--config", str(CONFIG)],
        capture_output=True,
        text=True,
        check=False,
    )
    assert r.returncode == 0, r.stdout + r.stderr


def test_excite_names_a_missing_og_sim_and_writes_nothing(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "e.ngc"
    assert main(["identify", "excite", "-o", str(out), "--og-sim", "/nonexistent/og-sim"]) == 1
    assert "/nonexistent/og-sim: no such executable (og-sim)" in capsys.readouterr().err
    assert not out.exists()


@pytest.fixture(scope="module")
def plant_logs(
    excitation: tuple[Path, str], tmp_path_factory: pytest.TempPathFactory
) -> dict[str, Path]:
    folder = tmp_path_factory.mktemp("logs")
    logs = {}
    for name in ("heavy", "light"):
        logs[name] = folder / f"{name}.csv"
        og_sim(excitation[0], REPO / "config" / f"plant_{name}.ini", logs[name])
    return logs


@pytest.mark.parametrize("plant", ["heavy", "light"])
def test_identify_recovers_the_plant_and_its_config_tracks_within_1_5x_of_plant_equal_model(
    plant: str, plant_logs: dict[str, Path], tmp_path: Path
) -> None:
    frag, report = tmp_path / "FRAG.ini", tmp_path / "REPORT.json"
    argv = ["identify", "run", str(plant_logs[plant]), "--config", str(CONFIG), "-o", str(frag)]
    assert main([*argv, "--report", str(report)]) == 0
    truth = plant_theta(REPO / "config" / f"plant_{plant}.ini")
    rep = json.loads(report.read_text())
    got = np.array([rep["parameters"][p]["value"] for p in PARAMS])
    rel = np.abs(got - truth)[:13] / truth[:13]
    assert np.all(rel[:7] < 0.02), dict(zip(PARAMS, rel))
    assert np.all(rel[7:13] < 0.10), dict(zip(PARAMS, rel))
    # The plant has no force offset; 1 N would be a model error.
    assert np.all(np.abs(got[13:]) < 1.0)
    assert rep["condition_number"] < 300 and rep["rank"] == len(PARAMS)
    assert all(v < 0.5 for v in rep["residual_rms_n"]["wls"])
    # The fragment loads: its values, and og-sim runs the controller with it over the base.
    cfg = read_config([CONFIG, frag])
    assert np.allclose(theta_from_config(cfg)[:13], got[:13], rtol=1e-5)
    assert "offset" in frag.read_text() and "relative std dev" in frag.read_text()
    # The target: with the identified config on the perturbed plant, every line of the
    # thesis program within 1.5x of the same line with plant = model (measured, heavy: rapid
    # 8.4 / dwell 3.6 / arc 4.8 um against 7.6 / 3.4 / 4.4; light 7.9 / 3.5 / 4.3; with the
    # nominal config 247 / 144 / 69 um and 243 / 116 / 67 um).
    program = REPO / "examples" / "thesis_circle.ngc"
    ident = by_line(og_sim(program, REPO / "config" / f"plant_{plant}.ini", None, CONFIG, frag))
    model = by_line(og_sim(program, REPO / "config" / "plant.ini", None, CONFIG))
    nominal = by_line(og_sim(program, REPO / "config" / f"plant_{plant}.ini", None, CONFIG))
    print(f"{plant}: per line identified {ident}, plant = model {model}, nominal {nominal}")
    for line in (8, 9, 10):
        assert ident[line] <= 1.5 * model[line], (line, ident[line], model[line])
        assert nominal[line] > 3 * ident[line]  # the perturbation is real


def _firmware_log(sim_log: Path, out: Path, inc_per_mm: float = 960.0) -> Path:
    """og-sim's log as og-firmware writes it: phase after t_s, compute_us and lateness_us
    at the end, 200 rows of hold (t_s = -1) before the run, joints quantised to increments."""
    lines = sim_log.read_text().splitlines()
    header = lines[0].split(",")
    iq = [header.index(f"q{i}_m") for i in (1, 2, 3)]
    inc = inc_per_mm * 1e3
    rows = []
    for k, line in enumerate(lines[1:]):
        cells = line.split(",")
        for j in iq:
            cells[j] = f"{round(float(cells[j]) * inc) / inc:.10f}"
        if k == 0:
            hold = ["-1", "2", *cells[1:], "120", "3"]
            rows += [",".join(hold)] * 200
        rows.append(",".join([cells[0], "3", *cells[1:], "120", "3"]))
    head = ",".join(["t_s", "phase", *header[1:], "compute_us", "lateness_us"])
    out.write_text("\n".join([head, *rows]) + "\n")
    return out


def test_identify_reads_an_og_firmware_log_with_encoder_quantisation(
    plant_logs: dict[str, Path],
    tmp_path: Path,
) -> None:
    log = _firmware_log(plant_logs["heavy"], tmp_path / "hil.csv")
    res = identify(read_ident_log(log, NOMINAL), NOMINAL, Options())
    assert res.log_kind == "og-firmware"
    truth = plant_theta(REPO / "config" / "plant_heavy.ini")
    rel = np.abs(res.theta - truth)[:13] / truth[:13]
    assert np.all(rel[:7] < 0.02) and np.all(rel[7:13] < 0.10), dict(zip(PARAMS, rel))


# ---------------------------------------------------------------------------------------------
# Refusals: the reason, and nothing written


def _refused(
    capsys: pytest.CaptureFixture[str],
    tmp_path: Path,
    log: Path,
    match: str,
    *extra: str,
    config: Path = CONFIG,
) -> None:
    """ogtool identify run exits 1 with the message on stderr; the previous fragment is kept,
    no report and no temporary file is left."""
    frag, report = tmp_path / "FRAG.ini", tmp_path / "REPORT.json"
    frag.write_text("; the previous fragment\n")
    argv = ["identify", "run", str(log), "--config", str(config), "-o", str(frag)]
    capsys.readouterr()
    assert main([*argv, "--report", str(report), *extra]) == 1
    err = capsys.readouterr().err
    assert re.search(match, err), err
    assert frag.read_text() == "; the previous fragment\n"
    assert not report.exists()
    assert sorted(p.name for p in tmp_path.iterdir() if p.name.startswith(".")) == []


def _edit(src: Path, dst: Path, row: int, column: str, value: str) -> Path:
    lines = src.read_text().splitlines()
    j = lines[0].split(",").index(column)
    cells = lines[row - 1].split(",")
    cells[j] = value
    lines[row - 1] = ",".join(cells)
    dst.write_text("\n".join(lines) + "\n")
    return dst


def test_identify_refuses_a_log_without_the_commands_naming_the_column(
    plant_logs: dict[str, Path],
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
) -> None:
    lines = plant_logs["light"].read_text().splitlines()
    j = lines[0].split(",").index("cmd2_permille")
    cut = [",".join(c for i, c in enumerate(ln.split(",")) if i != j) for ln in lines[:500]]
    log = tmp_path / "cut.csv"
    log.write_text("\n".join(cut) + "\n")
    _refused(capsys, tmp_path, log, r"cut.csv:1: missing column\(s\) cmd2_permille")


def test_identify_refuses_a_non_finite_cell_naming_row_and_column(
    plant_logs: dict[str, Path],
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
) -> None:
    log = _edit(plant_logs["light"], tmp_path / "nan.csv", 1234, "q2_m", "nan")
    _refused(capsys, tmp_path, log, "nan.csv:1234: column q2_m: 'nan' not finite")


def test_identify_refuses_a_log_with_a_fault_naming_the_row(
    plant_logs: dict[str, Path],
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
) -> None:
    log = _edit(plant_logs["light"], tmp_path / "fault.csv", 777, "fault", "4")
    _refused(capsys, tmp_path, log, "fault.csv:777: column fault: 4: the controller faulted")


def test_identify_refuses_a_servo_period_other_than_the_configs(
    plant_logs: dict[str, Path],
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
) -> None:
    cfg = tmp_path / "slow.ini"
    cfg.write_text(CONFIG.read_text().replace("period_us = 1000", "period_us = 2000"))
    _refused(
        capsys,
        tmp_path,
        plant_logs["light"],
        r"light.csv:3: column t_s: 0.001: step 0.001 s, but the config's \[servo\] period_us "
        r"is 2000",
        config=cfg,
    )


def test_identify_refuses_a_log_too_short_after_removing_rest_saying_the_number(
    plant_logs: dict[str, Path],
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
) -> None:
    log = tmp_path / "short.csv"
    log.write_text("\n".join(plant_logs["light"].read_text().splitlines()[:1500]) + "\n")
    _refused(
        capsys, tmp_path, log, r"too few usable samples on axis [xyz]: [0-9]+ after removing rest"
    )


def test_identify_refuses_a_poor_excitation_by_its_condition_number(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    # The thesis circle: one rapid and an arc in the xy plane, 2.7 s.
    log = tmp_path / "circle.csv"
    og_sim(REPO / "examples" / "thesis_circle.ngc", REPO / "config" / "plant_heavy.ini", log)
    _refused(
        capsys,
        tmp_path,
        log,
        r"excitation too poor: condition number [0-9.]+ .* > 300",
        "--min-samples",
        "10",
    )


def test_identify_refuses_a_parameter_whose_relative_std_dev_is_above_the_bound(
    plant_logs: dict[str, Path],
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
) -> None:
    # The legs are the least well determined (0.03-0.1 %): a bound of 0.02 % names them.
    _refused(
        capsys,
        tmp_path,
        plant_logs["heavy"],
        r"relative standard deviation above 0.02 %: .*leg_mass_x",
        "--max-rel-std",
        "0.02",
    )


def test_base_parameters_name_legs_and_platform_combinations_where_j_is_i_and_keep_them() -> None:
    # Accelerations at the isotropic pose (J = I), at rest: the platform's column is the sum
    # of the carriages', each leg's 2/3 of its carriage's plus 1/3 of the platform's (x and y
    # legs plus g/6 on z: the z offset), the friction columns are zero. Those keep the
    # config's values; the carriages absorb the rest.
    rng = np.random.default_rng(2)
    n = 600
    q = np.full((n, 3), NOMINAL.leg_length_m)
    qdd = rng.normal(0, 5, (n, 3))
    prior = theta_from_config(NOMINAL)
    truth = prior * np.linspace(1.05, 1.2, len(PARAMS))
    w = regressor(q, np.zeros((n, 3)), qdd, NOMINAL)
    y = np.einsum("kip,p->ki", w, truth)
    s = Samples(
        w=w.transpose(1, 0, 2).reshape(-1, len(PARAMS)),
        y=y.T.reshape(-1),
        axis=np.repeat(np.arange(3), n),
        n_time_samples=n,
        n_removed_rest=[0, 0, 0],
        decimate=1,
    )
    res = solve(s, NOMINAL, Options(max_cond=1e9, max_rel_std_pct=1e9), "iso", "synthetic")
    fixed = [j for j, ok in enumerate(res.identified) if not ok]
    assert [PARAMS[j] for j in fixed] == [
        *(f"leg_mass_{a}" for a in "xyz"),
        "platform_mass",
        *(f"viscous_{a}" for a in "xyz"),
        *(f"coulomb_{a}" for a in "xyz"),
    ]
    assert res.rank == len(PARAMS) - 10
    assert res.dependent["platform_mass"] == (
        "its column is a combination of the others: platform_mass ≈ +1·carriage_mass_x "
        "+1·carriage_mass_y +1·carriage_mass_z"
    )
    assert res.dependent["leg_mass_x"] == (
        "its column is a combination of the others: leg_mass_x ≈ +1·carriage_mass_x "
        "+0.333·carriage_mass_y +0.333·carriage_mass_z +1.63·offset_z"
    )
    assert "never moves" in res.dependent["viscous_y"]
    assert np.array_equal(res.theta[fixed], prior[fixed])
    # carriage_i + Δplatform + 2/3 Δleg_i + 1/3 Σ Δleg; the z offset takes g/6 of the x, y legs.
    d = truth - prior
    for i in range(3):
        want = truth[i] + d[6] + 2 / 3 * d[3 + i] + d[3:6].sum() / 3
        assert res.theta[i] == pytest.approx(want, rel=1e-9)
    assert res.theta[15] == pytest.approx(truth[15] + 9.81 / 6 * (d[3] + d[4]), rel=1e-9)
