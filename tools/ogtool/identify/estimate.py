"""IDIM least squares from a closed-loop log (Gautier & Khalil): filtered positions, central
differences, the force from the drive commands, parallel filtering and decimation, rest rows
removed, ordinary then weighted least squares, the base parameters (docs/identification.md)."""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import numpy.typing as npt

from ogtool.errors import IdentificationError, OgToolError
from ogtool.files import write_text_atomic
from ogtool.identify.config import FRAGMENT_RANGES, IdentConfig
from ogtool.identify.model import AXES, N_PARAMS, PARAMS, UNITS, regressor, theta_from_config
from ogtool.logcsv import Columns, read_log

FloatArray = npt.NDArray[np.float64]
BoolArray = npt.NDArray[np.bool_]

SIM_COLUMNS = (
    "t_s",
    *(f"q{i}_m" for i in (1, 2, 3)),
    *(f"cmd{i}_permille" for i in (1, 2, 3)),
    "fault",
)
FIRMWARE_EXTRA = ("phase", "compute_us", "lateness_us")
RUN_PHASES = (1, 2, 3)  # approach, hold, run

# Defaults (docs/identification.md, "Choices").
DEFAULT_CUTOFF_HZ = 20.0
DEFAULT_DELAY_PERIODS = 1.5
DEFAULT_REST_M_S = 0.02
DEFAULT_MIN_ROWS = 200
DEFAULT_MAX_COND = 300.0
DEFAULT_MAX_REL_STD_PCT = 5.0
# A column whose part not explained by the columns accepted before it is below this fraction of
# its norm (scaled regressor) is structurally unidentifiable: kept at its a-priori value.
RANK_TOL = 1e-3
# Order in which columns enter the base set: carriages, platform, friction, offsets, and last
# the legs, the lightest bodies, whose columns near J = I are combinations of the carriages',
# the platform's and the z offset's: in a degenerate excitation they keep their a-priori
# (CAD) values rather than absorb an offset.
PRIORITY = (0, 1, 2, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15, 3, 4, 5)
# The [dynamics] keys written, with the PARAMS they come from.
FRAGMENT_KEYS = (
    ("carriage_mass_kg", (0, 1, 2)),
    ("leg_mass_kg", (3, 4, 5)),
    ("platform_mass_kg", (6,)),
    ("viscous_n_s_m", (7, 8, 9)),
    ("coulomb_n", (10, 11, 12)),
)
OFFSETS = (13, 14, 15)


@dataclass(frozen=True)
class Options:
    """The knobs of ``ogtool identify run``."""

    delay_periods: float = DEFAULT_DELAY_PERIODS
    cutoff_hz: float = DEFAULT_CUTOFF_HZ
    decimate: int | None = None  # None: fs / (5 cutoff)
    rest_m_s: float = DEFAULT_REST_M_S
    min_rows: int = DEFAULT_MIN_ROWS
    max_cond: float = DEFAULT_MAX_COND
    max_rel_std_pct: float = DEFAULT_MAX_REL_STD_PCT

    def decimation(self, period_s: float) -> int:
        if self.decimate is not None:
            return self.decimate
        return max(1, int(1.0 / (period_s * 5.0 * self.cutoff_hz)))


@dataclass(frozen=True)
class Log:
    """The rows of a log the identification uses."""

    path: Path
    kind: str  # "og-sim" or "og-firmware"
    q_m: FloatArray  # (N, 3)
    cmd_permille: FloatArray  # (N, 3)
    first_row: int  # file line of the first row used (header = 1)


@dataclass
class Samples:
    """The stacked (decimated, filtered) least-squares system, one row per axis and sample."""

    w: FloatArray  # (rows, N_PARAMS)
    y: FloatArray  # (rows,)
    axis: npt.NDArray[np.int64]  # (rows,) 0..2
    n_time_samples: int
    n_removed_rest: list[int]
    decimate: int


@dataclass
class Result:
    """An identification: θ, its std devs, the base-parameter report, the fit figures."""

    log: str
    log_kind: str
    config: str
    theta: FloatArray
    std: FloatArray  # nan where not identified
    identified: list[bool]
    a_priori: FloatArray
    dependent: dict[str, str]  # parameter -> why it is not identifiable
    rank: int
    condition_number: float
    rel_std_pct: FloatArray
    residual_rms_n_ols: list[float]
    residual_rms_n_wls: list[float]
    sigma_n: list[float]
    rows_per_axis: list[int]
    removed_rest_per_axis: list[int]
    n_time_samples: int
    options: dict[str, float]
    weakest: list[tuple[str, float]] = field(default_factory=list)


def _cols(d: Columns, pattern: str) -> FloatArray:
    return np.stack([d[pattern.format(i)] for i in (1, 2, 3)], axis=1)


def read_ident_log(path: Path, cfg: IdentConfig) -> Log:
    """The rows to identify from, of an og-sim or an og-firmware log (told apart by the header:
    og-firmware's has phase, compute_us, lateness_us). Refuses a missing column, a fault, a
    servo period other than the config's, too few rows, naming file, row, column and value."""
    try:
        with path.open() as f:
            header = [h.strip() for h in f.readline().split(",")]
    except OSError as e:
        raise IdentificationError(f"{path}: cannot read: {e.strerror}") from e
    kind = "og-firmware" if "phase" in header else "og-sim"
    required = SIM_COLUMNS + (FIRMWARE_EXTRA if kind == "og-firmware" else ())
    try:
        d = read_log(path, required)
    except IdentificationError:
        raise
    except OgToolError as e:
        raise IdentificationError(str(e)) from e
    fault = d["fault"]
    bad = np.flatnonzero(fault != 0)
    if bad.size:
        k = int(bad[0])
        raise IdentificationError(
            f"{path}:{k + 2}: column fault: {fault[k]:g}: the controller faulted during the run "
            f"({bad.size} rows with a fault); record the excitation again"
        )
    t = d["t_s"]
    period = cfg.period_s
    if kind == "og-firmware":
        phase = d["phase"]
        rows = np.flatnonzero(np.isin(phase, RUN_PHASES))
        if rows.size == 0:
            raise IdentificationError(f"{path}: no rows in phase 1..3 (approach, hold, run)")
        gaps = np.flatnonzero(np.diff(rows) != 1)
        if gaps.size:
            k = int(rows[gaps[0] + 1])
            raise IdentificationError(
                f"{path}:{k + 2}: column phase: {phase[k]:g}: the rows of phases 1..3 are not "
                "contiguous"
            )
        timed = np.flatnonzero(t >= 0)  # t_s is -1 outside the run phase
    else:
        rows = np.arange(t.size)
        timed = rows
    if timed.size >= 2:
        steps = np.diff(t[timed]) / np.diff(timed)
        # t_s is printed with microseconds: allow the rounding of two of them.
        off = np.flatnonzero(np.abs(steps - period) > 1.5e-6)
        if off.size:
            k = int(timed[off[0] + 1])
            raise IdentificationError(
                f"{path}:{k + 2}: column t_s: {t[k]:g}: step {steps[off[0]]:g} s, but the "
                f"config's [servo] period_us is {period * 1e6:g} ({cfg.source}): log and "
                "config do not match"
            )
    return Log(
        path=path,
        kind=kind,
        q_m=_cols(d, "q{}_m")[rows],
        cmd_permille=_cols(d, "cmd{}_permille")[rows],
        first_row=int(rows[0]) + 2,
    )


def _lowpass(x: FloatArray, cutoff_hz: float, period_s: float) -> FloatArray:
    """Fourth-order Butterworth, forward and backward (zero phase), along axis 0."""
    from scipy import signal  # slow to import: not for the argument parser

    nyq = 0.5 / period_s
    if not 0 < cutoff_hz < nyq:
        raise IdentificationError(
            f"--cutoff-hz {cutoff_hz:g}: must be in (0, {nyq:g}) Hz, the Nyquist frequency of "
            f"the {period_s * 1e3:g} ms servo period (positions are filtered at twice it)"
        )
    sos = signal.butter(4, cutoff_hz / nyq, output="sos")
    out: FloatArray = signal.sosfiltfilt(sos, x, axis=0)
    return out


def delayed_force(cmd_permille: FloatArray, cfg: IdentConfig, delay_periods: float) -> FloatArray:
    """The force acting at each row's time: the command of row k is held over
    [t_k + T, t_k + 2T], so at t_k the mean of the commands of rows k-2 and k-1 (delay 1.5):
    linear interpolation of the command sequence at k - delay. The first rows (no command
    yet) get the first command."""
    n = cmd_permille.shape[0]
    x = np.arange(n, dtype=np.float64) - delay_periods
    f = np.stack([np.interp(x, np.arange(n), cmd_permille[:, i]) for i in range(3)], axis=1)
    out: FloatArray = f * cfg.rated_force_n / 1000.0
    return out


def build_samples(log: Log, cfg: IdentConfig, opt: Options) -> Samples:
    """The least-squares system: positions filtered (zero phase, at 2 x cutoff), velocities
    and accelerations by central differences, the regressor and the delayed force filtered
    alike at the cutoff (parallel filtering) and decimated; an axis's rows near rest
    (|q̇_i| < rest, and the filter's reach around) are removed: friction there is stiction,
    not in the model."""
    period = cfg.period_s
    n = log.q_m.shape[0]
    dec = opt.decimation(period)
    reach = max(1, math.ceil(1.0 / (opt.cutoff_hz * period)))  # one cutoff period
    if n < 2 * reach + 3:
        raise IdentificationError(
            f"{log.path}: too short: {n} rows, the filters alone need {2 * reach + 3}"
        )
    qf = _lowpass(log.q_m, 2.0 * opt.cutoff_hz, period)
    qd = (qf[2:] - qf[:-2]) / (2.0 * period)
    qdd = (qf[2:] - 2.0 * qf[1:-1] + qf[:-2]) / period**2
    q = qf[1:-1]
    force = delayed_force(log.cmd_permille, cfg, opt.delay_periods)[1:-1]
    w = regressor(q, qd, qdd, cfg)
    w = _lowpass(w.reshape(w.shape[0], -1), opt.cutoff_hz, period).reshape(w.shape)
    force = _lowpass(force, opt.cutoff_hz, period)
    rest = np.abs(qd) < opt.rest_m_s
    # The filters spread a sticking sample over about one cutoff period each way.
    spread = np.ones(2 * reach + 1)
    rest = np.stack(
        [np.convolve(rest[:, i].astype(float), spread, mode="same") > 0 for i in range(3)],
        axis=1,
    )
    # Edges: the filters' start-up, and the first rows whose force comes before the log.
    rest[:reach] = True
    rest[-reach:] = True
    keep_t = np.arange(0, q.shape[0], dec)
    removed = [int(np.count_nonzero(rest[keep_t, i])) for i in range(3)]
    ws, ys, ax = [], [], []
    for i in range(3):
        k = keep_t[~rest[keep_t, i]]
        ws.append(w[k, i, :])
        ys.append(force[k, i])
        ax.append(np.full(k.size, i, dtype=np.int64))
    return Samples(
        w=np.concatenate(ws),
        y=np.concatenate(ys),
        axis=np.concatenate(ax),
        n_time_samples=int(keep_t.size),
        n_removed_rest=removed,
        decimate=dec,
    )


def _why(j: int, coeffs: dict[int, float], cfg: IdentConfig) -> str:
    name = PARAMS[j]
    if not coeffs:
        if name.startswith(("viscous", "coulomb")):
            return "its axis never moves outside the rest band"
        return "its column is zero (not excited)"
    terms = " ".join(f"{c:+.3g}·{PARAMS[k]}" for k, c in coeffs.items())
    return f"its column is a combination of the others: {name} ≈ {terms}"


def base_parameters(
    w: FloatArray, cfg: IdentConfig
) -> tuple[list[int], dict[int, str], FloatArray]:
    """The base set: columns in PRIORITY order, each kept when its component orthogonal to the
    kept ones exceeds RANK_TOL of its norm (column-scaled regressor). Returns the kept indices,
    the others with the reason, and the column norms."""
    norms = np.linalg.norm(w, axis=0)
    kept: list[int] = []
    dependent: dict[int, str] = {}
    for j in PRIORITY:
        if norms[j] == 0:
            dependent[j] = _why(j, {}, cfg)
            continue
        col = w[:, j] / norms[j]
        if kept:
            basis = w[:, kept] / norms[kept]
            c, *_ = np.linalg.lstsq(basis, col, rcond=None)
            resid = float(np.linalg.norm(col - basis @ c))
        else:
            c, resid = np.zeros(0), 1.0
        if resid < RANK_TOL:
            # Coefficients in physical units: θ_j's column ≈ Σ c_k' column_k.
            phys = {k: float(ck * norms[j] / norms[k]) for k, ck in zip(kept, c)}
            big = {k: v for k, v in phys.items() if abs(v) > 1e-3}
            dependent[j] = _why(j, big, cfg)
        else:
            kept.append(j)
    return sorted(kept), dependent, norms


def identify(log: Log, cfg: IdentConfig, opt: Options) -> Result:
    """The least-squares identification of a log (build_samples, then solve)."""
    return solve(build_samples(log, cfg, opt), cfg, opt, str(log.path), log.kind)


def solve(s: Samples, cfg: IdentConfig, opt: Options, name: str, kind: str) -> Result:
    """OLS, then WLS with each axis's rows weighted by 1/sigma_i; parameters not identifiable
    stay at their a-priori (config) value. Refuses too few rows, a poor excitation."""
    rows = [int(np.count_nonzero(s.axis == i)) for i in range(3)]
    for i in range(3):
        if rows[i] < opt.min_rows:
            raise IdentificationError(
                f"{name}: too few usable samples on axis {AXES[i]}: {rows[i]} after "
                f"removing rest (|q̇| < {opt.rest_m_s:g} m/s: {s.n_removed_rest[i]} of "
                f"{s.n_time_samples}) and decimating by {s.decimate}; at least {opt.min_rows} "
                "needed: record a longer excitation (ogtool identify excite)"
            )
    prior = theta_from_config(cfg)
    kept, dep, norms = base_parameters(s.w, cfg)
    free = [j for j in range(N_PARAMS) if j not in kept]
    y = s.y - s.w[:, free] @ prior[free]
    wb = s.w[:, kept] / norms[kept]
    # Ordinary least squares.
    xb, *_ = np.linalg.lstsq(wb, y, rcond=None)
    r = y - wb @ xb
    p = len(kept)
    n = y.size
    rms_ols = [float(np.sqrt(np.mean(r[s.axis == i] ** 2))) for i in range(3)]
    sigma = [
        float(np.sqrt(np.sum(r[s.axis == i] ** 2) / max(1.0, rows[i] - p * rows[i] / n)))
        for i in range(3)
    ]
    if min(sigma) <= 0:
        sigma = [max(sg, 1e-12) for sg in sigma]
    # Weighted least squares, each axis's rows by 1/sigma_i.
    wt = 1.0 / np.array(sigma)[s.axis]
    ww = wb * wt[:, None]
    xw, *_ = np.linalg.lstsq(ww, y * wt, rcond=None)
    rw = (y - wb @ xw) * wt
    s2 = float(np.sum(rw**2) / max(1, n - p))
    sv = np.linalg.svd(ww / np.linalg.norm(ww, axis=0), compute_uv=False)
    cond = float(sv[0] / sv[-1]) if sv[-1] > 0 else math.inf
    cov = s2 * np.linalg.inv(ww.T @ ww)
    theta = prior.copy()
    std = np.full(N_PARAMS, math.nan)
    theta[kept] = xw / norms[kept]
    std[kept] = np.sqrt(np.diag(cov)) / norms[kept]
    with np.errstate(divide="ignore", invalid="ignore"):
        rel = 100.0 * std / np.abs(theta)
    rms_wls = [float(np.sqrt(np.mean(((y - wb @ xw)[s.axis == i]) ** 2))) for i in range(3)]
    result = Result(
        log=name,
        log_kind=kind,
        config=cfg.source,
        theta=theta,
        std=std,
        identified=[j in kept for j in range(N_PARAMS)],
        a_priori=prior,
        dependent={PARAMS[j]: why for j, why in dep.items()},
        rank=p,
        condition_number=cond,
        rel_std_pct=rel,
        residual_rms_n_ols=rms_ols,
        residual_rms_n_wls=rms_wls,
        sigma_n=sigma,
        rows_per_axis=rows,
        removed_rest_per_axis=s.n_removed_rest,
        n_time_samples=s.n_time_samples,
        options={
            "delay_periods": opt.delay_periods,
            "cutoff_hz": opt.cutoff_hz,
            "position_cutoff_hz": 2.0 * opt.cutoff_hz,
            "decimate": float(s.decimate),
            "rest_m_s": opt.rest_m_s,
        },
    )
    _refuse_poor(result, opt)
    return result


def _refuse_poor(res: Result, opt: Options) -> None:
    if not res.condition_number <= opt.max_cond:
        raise IdentificationError(
            f"{res.log}: excitation too poor: condition number {res.condition_number:.4g} of "
            f"the scaled base regressor > {opt.max_cond:g}; record a richer excitation "
            "(ogtool identify excite)"
        )
    phys = [j for j in range(N_PARAMS) if j not in OFFSETS and res.identified[j]]
    bad = [j for j in phys if not res.rel_std_pct[j] <= opt.max_rel_std_pct]
    if bad:
        what = ", ".join(f"{PARAMS[j]} {res.rel_std_pct[j]:.3g} %" for j in bad)
        raise IdentificationError(
            f"{res.log}: excitation too poor: relative standard deviation above "
            f"{opt.max_rel_std_pct:g} %: {what}"
        )
    for key, idx in FRAGMENT_KEYS:
        lo, hi = FRAGMENT_RANGES[key]
        for j in idx:
            v = res.theta[j]
            if not lo <= v <= hi:
                raise IdentificationError(
                    f"{res.log}: identified {PARAMS[j]} = {v:.6g} {UNITS[PARAMS[j]]} is outside "
                    f"what [dynamics] {key} accepts [{lo:g}, {hi:g}]: the log does not fit "
                    "the model (wrong config, delay or a machine fault?)"
                )


def _fmt(v: float) -> str:
    return f"{v:.6g}"


def fragment_text(res: Result) -> str:
    """The [dynamics] overlay: the identified values (a-priori where not identifiable)."""
    lines = [
        f"; [dynamics] identified by ogtool identify run from {Path(res.log).name} "
        f"({res.log_kind} log, {sum(res.rows_per_axis)} rows, condition number "
        f"{res.condition_number:.3g})",
        f"; a-priori model: {res.config}",
        "; overlay: og-sim --config config/orthoglide.ini --config THIS.ini",
        "; not written (no [dynamics] key): constant force offsets "
        + ", ".join(
            f"{AXES[i]} {res.theta[j]:+.3g} N" if res.identified[j] else f"{AXES[i]} -"
            for i, j in enumerate(OFFSETS)
        ),
        "",
        "[dynamics]",
    ]
    for key, idx in FRAGMENT_KEYS:
        notes = []
        for j in idx:
            label = PARAMS[j].rsplit("_", 1)[-1] if len(idx) == 3 else ""
            if res.identified[j]:
                notes.append(f"{label} {res.rel_std_pct[j]:.2g} %".strip())
            else:
                notes.append(f"{label} a priori (not identifiable)".strip())
        lines.append(f"; relative std dev: {', '.join(notes)}")
        lines.append(f"{key} = {' '.join(_fmt(res.theta[j]) for j in idx)}")
    return "\n".join(lines) + "\n"


def report_dict(res: Result) -> dict[str, object]:
    """The report JSON."""

    def num(v: float) -> float | None:
        return float(v) if math.isfinite(v) else None

    return {
        "log": res.log,
        "log_kind": res.log_kind,
        "config": res.config,
        "parameters": {
            name: {
                "value": float(res.theta[j]),
                "unit": UNITS[name],
                "identified": res.identified[j],
                "a_priori": float(res.a_priori[j]),
                "std": num(res.std[j]),
                "rel_std_pct": num(res.rel_std_pct[j]) if res.identified[j] else None,
            }
            for j, name in enumerate(PARAMS)
        },
        "not_identifiable": res.dependent,
        "rank": res.rank,
        "n_params": N_PARAMS,
        "condition_number": res.condition_number,
        "residual_rms_n": {"ols": res.residual_rms_n_ols, "wls": res.residual_rms_n_wls},
        "sigma_n": res.sigma_n,
        "rows_per_axis": res.rows_per_axis,
        "removed_rest_per_axis": res.removed_rest_per_axis,
        "time_samples": res.n_time_samples,
        "options": res.options,
    }


def summary(res: Result) -> str:
    """The readable summary on stdout."""
    out = [
        f"{res.log} ({res.log_kind}): {sum(res.rows_per_axis)} rows "
        f"(x {res.rows_per_axis[0]}, y {res.rows_per_axis[1]}, z {res.rows_per_axis[2]}) of "
        f"{res.n_time_samples} samples after decimating by {int(res.options['decimate'])}; "
        f"rest removed (|q̇| < {res.options['rest_m_s']:g} m/s) "
        f"x {res.removed_rest_per_axis[0]}, y {res.removed_rest_per_axis[1]}, "
        f"z {res.removed_rest_per_axis[2]}",
        f"base parameters: {res.rank} of {N_PARAMS}, condition number "
        f"{res.condition_number:.4g} (column-scaled, weighted)",
        f"{'parameter':<18}{'identified':>12}{'a priori':>10}{'std dev':>11}{'rel':>9}",
    ]
    for j, name in enumerate(PARAMS):
        unit = UNITS[name]
        if res.identified[j]:
            out.append(
                f"{name:<18}{res.theta[j]:>12.5g}{res.a_priori[j]:>10.4g}{res.std[j]:>11.3g}"
                f"{res.rel_std_pct[j]:>8.2g}%  {unit}"
            )
        else:
            out.append(f"{name:<18}{'(a priori)':>12}{res.a_priori[j]:>10.4g}{'-':>11}{'-':>9}")
    for name, why in res.dependent.items():
        out.append(f"not identifiable: {name}: {why}; kept at the config's value")
    out.append(
        "residual RMS (N): OLS "
        + " ".join(f"{v:.3g}" for v in res.residual_rms_n_ols)
        + ", WLS "
        + " ".join(f"{v:.3g}" for v in res.residual_rms_n_wls)
    )
    out.append("force offsets are reported only: the controller's [dynamics] has no key for them")
    return "\n".join(out)


def write_outputs(res: Result, fragment: Path, report: Path | None) -> None:
    """The fragment, then the report, each atomically; folders checked before either."""
    for path in (fragment, report):
        if path is not None and not path.resolve().parent.is_dir():
            raise IdentificationError(f"{path}: no such folder {path.parent}")
    write_text_atomic(fragment, fragment_text(res))
    if report is not None:
        write_text_atomic(report, json.dumps(report_dict(res), indent=2) + "\n")
