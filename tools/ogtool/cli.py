"""The ogtool command line."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path

from ogtool.errors import OgToolError


def _cmd_plot(args: argparse.Namespace) -> int:
    from ogtool.plot import plot_log

    for path in plot_log(Path(args.log), Path(args.output)):
        print(path)
    return 0


def _parse_gauge(spec: str) -> int | None:
    """canopen:NODE -> the node id; prompt -> None."""
    if spec == "prompt":
        return None
    kind, _, node = spec.partition(":")
    try:
        node_id = int(node, 0)
    except ValueError:
        node_id = -1
    if kind != "canopen" or not 1 <= node_id <= 127:
        raise OgToolError(f"--gauge {spec!r}: expected canopen:NODE (1..127) or prompt")
    return node_id


def _cmd_measure(args: argparse.Namespace) -> int:
    from ogtool import measure as me
    from ogtool.files import write_text_atomic
    from ogtool.mdi import MdiClient
    from ogtool.offsets import open_network

    node_id = _parse_gauge(args.gauge)
    out = Path(args.output)
    if not out.parent.is_dir():
        raise OgToolError(f"-o {out}: no such folder {out.parent}")
    gauge: me.Gauge
    home = None
    if node_id is not None and not args.can:
        raise OgToolError("--gauge canopen:NODE needs --can IFACE")
    # og-firmware configures the drives by SDO when it starts: ours wait until it is done.
    with MdiClient(Path(args.mdi)) as mdi:
        mdi.wait_ready()
    network = open_network(args.can) if args.can else None
    if network is not None:
        try:
            home = me.read_home_offsets(network, Path(args.drive_eds))
        except OgToolError:
            network.disconnect()
            raise
    if node_id is None:
        gauge = me.PromptGauge()
        if network is not None:
            network.disconnect()
    else:
        assert network is not None
        gauge = me.CanopenGauge(network, node_id, Path(args.eds))
    try:
        with MdiClient(Path(args.mdi)) as mdi:
            try:
                readings, joints = me.run_procedure(mdi, gauge, args.repeats, me.progress_bar)
            except OgToolError as e:
                partial = getattr(e, "partial", None)
                if partial and partial[0]:
                    keep = out.with_name(out.name + ".partial")
                    write_text_atomic(keep, me.measurement_csv(*partial, home))
                    raise OgToolError(f"{e} ({len(partial[0])} readings kept in {keep})") from e
                raise
    finally:
        gauge.close()
    write_text_atomic(out, me.measurement_csv(readings, joints, home))
    print(f"wrote {out}: {len(readings)} readings")
    return 0


def _cmd_report(args: argparse.Namespace) -> int:
    from ogtool.report import hil_report

    print(
        hil_report(
            Path(args.summary),
            Path(args.sim) if args.sim else None,
            Path(args.bus_log) if args.bus_log else None,
            (Path(args.compare_logs[0]), Path(args.compare_logs[1])) if args.compare_logs else None,
        )
    )
    return 0


def _cmd_calibrate(args: argparse.Namespace) -> int:
    from ogtool.calib.calibrate import calibrate_file, summary, write_result

    config = Path(args.config) if args.config else None
    result = calibrate_file(Path(args.meas), args.method, args.params, args.noise_mm, config)
    if args.output:
        write_result(Path(args.output), result)
    print(summary(result))
    if args.output:
        print(f"wrote {args.output}")
    return 0


def _cmd_offsets(args: argparse.Namespace) -> int:
    from ogtool import offsets as off

    result = None
    if args.action == "write":
        result = off.load_result(Path(args.result), args.inc_per_mm)  # before touching the bus
    network = off.open_network(args.can, args.interface)
    try:
        drives = off.Drives(network, Path(args.eds), args.timeout)
        if result is None:
            print(off.format_states(off.read_states(drives), args.inc_per_mm))
        else:
            off.write_offsets(
                drives,
                result,
                store=args.store,
                dry_run=args.dry_run,
                base=args.base,
                inc_per_mm=args.inc_per_mm,
            )
    finally:
        network.disconnect()
    return 0


def _add_offsets_parser(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    from ogtool.offsets import DEFAULT_EDS, DEFAULT_INC_PER_MM

    off = sub.add_parser(
        "offsets", help="read or write the drives' home offsets 0x607C (docs/offsets.md)"
    )
    actions = off.add_subparsers(dest="action", required=True)
    read = actions.add_parser("read", help="print 0x607C, 0x6064 and the state of each drive")
    write = actions.add_parser("write", help="write a calibration result into 0x607C, all or none")
    write.add_argument("result", help="RESULT.json of ogtool calibrate")
    write.add_argument("--dry-run", action="store_true", help="print the plan, write nothing")
    write.add_argument(
        "--store",
        action=argparse.BooleanOptionalAction,
        default=True,
        help='save with 0x1010:1 "save" after the write (default: --store)',
    )
    base = write.add_mutually_exclusive_group()
    base.add_argument(
        "--relative",
        dest="base",
        action="store_const",
        const="relative",
        help="add the offsets to the drives' current 0x607C (measured with them in place)",
    )
    base.add_argument(
        "--absolute",
        dest="base",
        action="store_const",
        const="absolute",
        help="the offsets replace the drives' 0x607C (measured with none)",
    )
    write.set_defaults(base="auto")
    for p in (read, write):
        p.add_argument("--can", default="can0", help="CAN interface (default can0)")
        p.add_argument("--interface", default="socketcan", help="python-can interface type")
        p.add_argument("--eds", default=str(DEFAULT_EDS), help="the drives' EDS")
        p.add_argument("--timeout", type=float, default=1.0, help="SDO timeout, s (default 1)")
        p.add_argument(
            "--inc-per-mm",
            type=float,
            default=DEFAULT_INC_PER_MM,
            help=f"encoder increments per mm (default {DEFAULT_INC_PER_MM:g})",
        )
    off.set_defaults(func=_cmd_offsets)


def _identify_configs(args: argparse.Namespace) -> list[Path]:
    if args.config:
        return [Path(c) for c in args.config]
    default = Path(__file__).resolve().parents[2] / "config" / "orthoglide.ini"
    return [default] if default.is_file() else []


def _cmd_identify_excite(args: argparse.Namespace) -> int:
    from ogtool.identify.config import read_config
    from ogtool.identify.excite import excite

    configs = _identify_configs(args)
    text, _ = excite(
        Path(args.output),
        configs,
        read_config(configs),
        seed=args.seed,
        duration_s=args.duration,
        candidates=args.candidates,
        margin_m=args.margin_m,
        og_sim=args.og_sim,
        og_firmware=args.og_firmware,
    )
    print(text)
    return 0


def _cmd_identify_run(args: argparse.Namespace) -> int:
    from ogtool.identify.config import read_config
    from ogtool.identify.estimate import Options, identify, read_ident_log, summary, write_outputs

    configs = [Path(c) for c in args.config]
    cfg = read_config(configs)
    opt = Options(
        delay_periods=args.delay_periods,
        cutoff_hz=args.cutoff_hz,
        decimate=args.decimate,
        rest_m_s=args.rest_m_s,
        min_rows=args.min_samples,
        max_cond=args.max_cond,
        max_rel_std_pct=args.max_rel_std,
    )
    if opt.decimate is not None and opt.decimate < 1:
        raise OgToolError(f"--decimate {opt.decimate}: must be >= 1")
    res = identify(read_ident_log(Path(args.log), cfg), cfg, opt)
    report = Path(args.report) if args.report else None
    write_outputs(res, Path(args.output), report)
    print(summary(res))
    print(f"wrote {args.output}" + (f" and {args.report}" if report else ""))
    return 0


def _add_identify_parser(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    from ogtool.identify import estimate as est
    from ogtool.identify import excite as exc

    ident = sub.add_parser(
        "identify", help="dynamic identification: masses and friction (docs/identification.md)"
    )
    actions = ident.add_subparsers(dest="action", required=True)
    ex = actions.add_parser("excite", help="write an excitation program (G-code)")
    ex.add_argument("-o", "--output", required=True, help="EXC.ngc to write")
    ex.add_argument(
        "--config",
        action="append",
        help="controller ini, repeatable, later files override (default config/orthoglide.ini)",
    )
    ex.add_argument("--seed", type=int, default=exc.DEFAULT_SEED, help="random seed (1)")
    ex.add_argument(
        "--duration",
        type=float,
        default=exc.DEFAULT_DURATION_S,
        help=f"program duration, s, about (default {exc.DEFAULT_DURATION_S:g})",
    )
    ex.add_argument(
        "--candidates",
        type=int,
        default=exc.DEFAULT_CANDIDATES,
        help=f"random programs compared (default {exc.DEFAULT_CANDIDATES})",
    )
    ex.add_argument(
        "--margin-m",
        type=float,
        default=exc.DEFAULT_MARGIN_M,
        help=f"workspace cube shrunk by this, m (default {exc.DEFAULT_MARGIN_M:g})",
    )
    ex.add_argument("--og-sim", help="og-sim (default: $OG_BIN, build/bin, PATH)")
    ex.add_argument("--og-firmware", help="og-firmware (default: $OG_BIN, build/bin, PATH)")
    ex.set_defaults(func=_cmd_identify_excite)

    run = actions.add_parser("run", help="identify from an og-sim or og-firmware log")
    run.add_argument("log", help="LOG.csv of og-sim --log or og-firmware --log")
    run.add_argument(
        "--config",
        action="append",
        required=True,
        help="the controller ini of the run (a-priori values, period), repeatable",
    )
    run.add_argument("-o", "--output", required=True, help="FRAG.ini: the [dynamics] overlay")
    run.add_argument("--report", help="REPORT.json")
    run.add_argument(
        "--delay-periods",
        type=float,
        default=est.DEFAULT_DELAY_PERIODS,
        help=f"command to force delay, servo periods (default {est.DEFAULT_DELAY_PERIODS:g})",
    )
    run.add_argument(
        "--cutoff-hz",
        type=float,
        default=est.DEFAULT_CUTOFF_HZ,
        help=f"parallel filter cutoff, positions at twice it (default {est.DEFAULT_CUTOFF_HZ:g})",
    )
    run.add_argument("--decimate", type=int, help="keep one sample in N (default 1 / (5 T fc))")
    run.add_argument(
        "--rest-m-s",
        type=float,
        default=est.DEFAULT_REST_M_S,
        help=f"an axis slower than this is at rest: its rows dropped (default "
        f"{est.DEFAULT_REST_M_S:g})",
    )
    run.add_argument(
        "--min-samples",
        type=int,
        default=est.DEFAULT_MIN_ROWS,
        help=f"usable rows needed per axis (default {est.DEFAULT_MIN_ROWS})",
    )
    run.add_argument(
        "--max-cond",
        type=float,
        default=est.DEFAULT_MAX_COND,
        help=f"largest condition number accepted (default {est.DEFAULT_MAX_COND:g})",
    )
    run.add_argument(
        "--max-rel-std",
        type=float,
        default=est.DEFAULT_MAX_REL_STD_PCT,
        help=f"largest relative std dev accepted, %% (default {est.DEFAULT_MAX_REL_STD_PCT:g})",
    )
    run.set_defaults(func=_cmd_identify_run)


def build_parser() -> argparse.ArgumentParser:
    """The argument parser with every subcommand."""
    parser = argparse.ArgumentParser(prog="ogtool", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)

    plot = sub.add_parser("plot", help="plot a closed-loop log (og-sim, og-firmware) as PNGs")
    plot.add_argument("log", help="the CSV log")
    plot.add_argument("-o", "--output", required=True, help="folder for the PNGs")
    plot.set_defaults(func=_cmd_plot)

    meas = sub.add_parser(
        "measure", help="run the calibration measurement through og-firmware's MDI socket"
    )
    meas.add_argument("--mdi", required=True, help="og-firmware's MDI socket")
    meas.add_argument("--can", help="CAN interface of the indicator (--gauge canopen:NODE)")
    meas.add_argument(
        "--gauge", default="canopen:32", help="canopen:NODE (default canopen:32) or prompt"
    )
    meas.add_argument("--repeats", type=int, default=2, help="repeats per configuration (2)")
    meas.add_argument(
        "--eds",
        default=str(Path(__file__).resolve().parents[2] / "config" / "indicator.eds"),
        help="the indicator's EDS",
    )
    meas.add_argument(
        "--drive-eds",
        default=str(Path(__file__).resolve().parents[2] / "config" / "drive.eds"),
        help="the drives' EDS (their 0x607C is recorded)",
    )
    meas.add_argument("-o", "--output", required=True, help="MEAS.csv to write")
    meas.set_defaults(func=_cmd_measure)

    report = sub.add_parser("report", help="the figures of a HIL run (og-firmware's summary)")
    report.add_argument("summary", help="og-firmware --summary-json FILE")
    report.add_argument("--sim", help="og-sim's summary of the same program and config")
    report.add_argument("--bus-log", help="candump -L log of the run: SYNC period statistics")
    report.add_argument(
        "--compare-logs",
        nargs=2,
        metavar=("HIL_CSV", "SIM_CSV"),
        help="og-firmware's and og-sim's --log of the same run: compared period by period",
    )
    report.set_defaults(func=_cmd_report)

    cal = sub.add_parser(
        "calibrate", help="encoder offsets from dial-indicator readings (docs/calibration.md)"
    )
    cal.add_argument("meas", help="measurement CSV: axis,lateral,pose,reading_mm,repeat")
    cal.add_argument("--method", required=True, choices=("thesis6", "thesis12", "nonlinear"))
    cal.add_argument(
        "--params",
        default="offsets",
        choices=("offsets", "offsets+lengths", "offsets+directions", "all", "all+origins"),
        help="parameters the nonlinear fit adjusts (default: offsets)",
    )
    cal.add_argument(
        "--noise-mm", type=float, default=0.01, help="indicator noise, 1 sigma (default 0.01)"
    )
    cal.add_argument("--config", help="controller ini (leg_length_m, encoder_inc_per_mm)")
    cal.add_argument("-o", "--output", help="RESULT.json, written only on success")
    cal.set_defaults(func=_cmd_calibrate)
    _add_offsets_parser(sub)
    _add_identify_parser(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ogtool console script; returns the exit status."""
    args = build_parser().parse_args(argv)
    try:
        return int(args.func(args))
    except OgToolError as e:
        print(f"ogtool: {e}", file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
