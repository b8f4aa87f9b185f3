"""The ``mckibben`` command line: thin over the library (parse, call, print).

Only the standard library and :mod:`mckibben.errors` load with this module: each command imports what it
runs (numpy, numba, scipy, matplotlib, the subpackages) inside its function, so ``mckibben --help`` and a
usage error answer at once.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time

from .errors import MckibbenError

__all__ = ["main", "build_parser"]


_MODEL_DEFAULTS = {"xmax": 0.1, "load_ratio": 0.1, "mass_ratio": 0.05, "viscous_ratio": 0.5,
                   "fs_ratio": 0.1, "fk_ratio": 0.7, "vk": 0.15}
"""Defaults of the phenomenological model flags (Section 2.2); the flags default to None so that a flag
that does not apply can be refused instead of ignored."""
def _law_flags(name: str) -> tuple[str, ...]:
    """The friction laws of the registry whose ``from_ratios`` takes the ratio ``name``."""
    from .models.friction import friction_names, friction_ratios

    return tuple(law for law in friction_names() if name in friction_ratios(law))


def _model_flags(p: argparse.ArgumentParser, *, t_end: float = 10.0, reference: bool = True,
                 twin: bool = True, horizon_of: str | None = None, controllers: bool = True) -> None:
    """Model, controller and reference flags; ``horizon_of`` names the option the horizon flags serve."""
    g = p.add_argument_group("model (Section 2.2 defaults)")
    if controllers:
        from .models.friction import friction_names

        g.add_argument("--friction", choices=friction_names(), default="viscous",
                       help="damping law, any of the friction registry (default: viscous)")
    else:
        g.add_argument("--friction", default="viscous", help="damping law (default: viscous)")
    g.add_argument("--xmax", type=float, default=None, help="maximum contraction x_max, m (0.1)")
    g.add_argument("--load-ratio", type=float, default=None, help="r_M = M g / F_max (0.1)")
    g.add_argument("--mass-ratio", type=float, default=None, help="r_m = m g / F_max (0.05)")
    g.add_argument("--viscous-ratio", type=float, default=None, help="f_v / F_max, s/m, viscous (0.5)")
    g.add_argument("--fs-ratio", type=float, default=None, help="F_s / F_max, textile/coulomb (0.1)")
    g.add_argument("--fk-ratio", type=float, default=None, help="F_k / F_max, textile (0.7)")
    g.add_argument("--vk", type=float, default=None, help="speed constant v_k, m/s, textile (0.15)")
    _controller_flags(p, twin=twin, full=controllers)
    r = p.add_argument_group("reference and horizon")
    r.add_argument("--xd", type=float, default=0.07, help="step target x_d, m (0.07)")
    if reference:
        r.add_argument("--reference", default=None,
                       help="instead of --xd: step:X | step:X0:X1[:T] | steps:T0=X0,T1=X1,... | "
                            "sine:OFFSET:AMP:FREQ (m, s, Hz)")
    if horizon_of is None:
        r.add_argument("--t-end", type=float, default=t_end, help=f"horizon, s ({t_end:g})")
        r.add_argument("--dt", type=float, default=1e-3, help="output step, s (0.001)")
    else:
        r.add_argument("--t-end", type=float, default=None, help=f"horizon of {horizon_of}, s ({t_end:g})")
        r.add_argument("--dt", type=float, default=None, help=f"output step of {horizon_of}, s (0.001)")


_REQUIRED_DEFAULTS = {"k_i": 10.0}
"""Command-line defaults of controller fields the classes leave required (the integral's gain, Section 2.2)."""
_FIELD_TYPES = {"bool": "flag", "str": str}


def _controller_flags(p: argparse.ArgumentParser, *, twin: bool, full: bool) -> None:
    """``--controller NAME`` and every registered controller's own flags (from its ``OPTIONS``).

    Building the flags imports the controller classes (and numba); ``full`` is False when the command
    being parsed does not use them, so that ``mckibben --help`` stays quick.
    """
    import dataclasses

    from .control.registry import controller_class, controller_names

    c = p.add_argument_group("controller")
    c.add_argument("--controller", choices=controller_names(), default="integral",
                   help="control law (default: integral, Eq. (7))")
    if not full:
        return
    seen: dict[str, list[str]] = {}
    helps: dict[str, tuple[str, object]] = {}
    for name in controller_names():
        cls = controller_class(name)
        types = {f.name: str(f.type) for f in dataclasses.fields(cls)}
        for flag, (fld, text) in getattr(cls, "OPTIONS", {}).items():
            seen.setdefault(flag, []).append(name)
            helps.setdefault(flag, (text, _FIELD_TYPES.get(types.get(fld, "float"), float)))
    for flag, names in seen.items():
        text, kind = helps[flag]
        if twin and flag == "ki":
            text += "; bar/(m s) for --plant twin with the integral law (default: the preset's tuned gain)"
        text = f"{text} [{', '.join(names)}]"
        if kind == "flag":
            c.add_argument(f"--{flag}", action="store_true", default=None, help=text)
        elif flag == "lag-on":
            c.add_argument(f"--{flag}", choices=("control", "reference"), default=None, help=text)
        else:
            c.add_argument(f"--{flag}", type=kind, default=None, help=text)


def _controller_params(args) -> dict:
    """The chosen controller's fields from the flags given; a flag of another controller is refused."""
    from .control.registry import controller_class
    from .errors import ParameterError

    cls = controller_class(args.controller)
    options = getattr(cls, "OPTIONS", {})
    known = _all_controller_flags()
    params = {}
    for dest, value in vars(args).items():
        flag = dest.replace("_", "-")
        if value is None or flag not in known:
            continue
        if flag not in options:
            raise ParameterError(
                f"`--{flag}` does not apply to --controller {args.controller} "
                f"(its flags: {', '.join('--' + f for f in options)})"
            )
        params[options[flag][0]] = value
    return params


def _all_controller_flags() -> set[str]:
    """Every flag some registered controller takes."""
    from .control.registry import controller_class, controller_names

    return {flag for n in controller_names() for flag in getattr(controller_class(n), "OPTIONS", {})}


def _model_values(args, *, twin: bool) -> None:
    """Refuse model flags that do not apply to the chosen plant or friction law; fill in the defaults."""
    from .errors import ParameterError

    for name, default in _MODEL_DEFAULTS.items():
        flag = "--" + name.replace("_", "-")
        given = getattr(args, name) is not None
        if given and twin:
            raise ParameterError(f"`{flag}` does not apply to --plant {args.plant}: the preset or --file sets the muscle")
        laws = _law_flags(name)
        if given and laws and args.friction not in laws:
            raise ParameterError(f"`{flag}` applies to the {'/'.join(laws)} law only; got --friction {args.friction}")
        if not given:
            setattr(args, name, default)
    if twin and getattr(args, "lag_on", None) is not None:
        raise ParameterError(f"`--lag-on` does not apply to --plant {args.plant}: its lag acts on the control")


def _twin_flags(p: argparse.ArgumentParser) -> None:
    t = p.add_argument_group("rig twin (--plant twin) and antagonistic joint (--plant joint)")
    t.add_argument("--plant", choices=("phenomenological", "twin", "joint"), default="phenomenological",
                   help="Section 2 model (default), the Section 3 rig twin, or the antagonistic joint")
    src = t.add_mutually_exclusive_group()
    src.add_argument("--preset", default=None,
                     help="twin: one of the paper's prototypes (rayon, plastic, metal); joint: laas-elbow, rayon-joint")
    src.add_argument("--file", metavar="FILE.toml", default=None, help="a muscle or rig TOML file (a joint file for --plant joint)")
    t.add_argument("--load-kg", type=float, default=None,
                   help="twin: load on the chain, kg (1); joint: a mass at the link's load arm, kg (the file's, 0)")
    t.add_argument("--p0", type=float, default=None, help="joint: co-contraction pressure P0, bar (the file's)")
    t.add_argument("--pressure", choices=("lag", "twin"), default=None,
                   help="joint: ideal pressure lag or the pneumatic twin (the file's)")
    t.add_argument("--p0-schedule", default=None, metavar="T=BAR,...",
                   help="joint: P0 over time, piecewise linear (s=bar pairs, e.g. 0=1,4=1,8=4): a stiffness command")


def _twin_values(args) -> None:
    """Refuse the twin's and the joint's flags where they would be ignored; fill in the default load."""
    from .errors import ParameterError

    if args.plant == "phenomenological":
        for flag, value in (("--preset", args.preset), ("--file", args.file), ("--load-kg", args.load_kg)):
            if value is not None:
                raise ParameterError(f"`{flag}` needs --plant twin or joint; got --plant {args.plant}")
    if args.plant != "joint":
        for flag, value in (("--p0", getattr(args, "p0", None)), ("--pressure", getattr(args, "pressure", None)),
                            ("--p0-schedule", getattr(args, "p0_schedule", None))):
            if value is not None:
                raise ParameterError(f"`{flag}` needs --plant joint; got --plant {args.plant}")
    if args.plant == "twin" and args.preset is not None and args.preset not in ("rayon", "plastic", "metal"):
        raise ParameterError(f"`--preset` must be one of 'rayon', 'plastic', 'metal' for --plant twin; got {args.preset!r}")
    if args.load_kg is None and args.plant != "joint":
        args.load_kg = 1.0


class _Parser(argparse.ArgumentParser):
    """An argument parser whose usage errors are one line (the usage is one ``--help`` away)."""

    def error(self, message: str):
        self.exit(2, f"{self.prog}: error: {message} (see `{self.prog} --help`)\n")


def _version() -> str:
    """The installed package's version (its metadata), or a note when it is not installed."""
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("mckibben")
    except PackageNotFoundError:
        return "(not installed: no package metadata)"


_CONTROLLER_COMMANDS = ("simulate", "stability", "sweep")
"""Commands with controller flags: only these import the controller classes to build them."""


def _command_of(argv: list[str] | None) -> str | None:
    """The subcommand named in ``argv`` (the first word that is not an option), if any."""
    for word in argv or ():
        if not word.startswith("-"):
            return word
    return None


def build_parser(argv: list[str] | None = None) -> argparse.ArgumentParser:
    """The argument parser of the ``mckibben`` command.

    With ``argv`` (what :func:`main` passes), the controllers' own flags are
    built only for a command that uses them, so ``mckibben --help`` does not
    import the compiled laws; without it, every flag is built.
    """
    full = argv is None or _command_of(argv) in _CONTROLLER_COMMANDS
    parser = _Parser(
        prog="mckibben",
        description="Single-integral-action control of McKibben muscles (Tondu 2014).",
    )
    parser.add_argument("--version", action="version", version=f"%(prog)s {_version()}")
    sub = parser.add_subparsers(dest="command", required=True)
    _add_simulate_parser(sub, full=full)
    _add_stability_parser(sub, full=full)
    _add_sweep_parser(sub, full=full)
    _add_muscle_parser(sub)
    _add_joint_parser(sub)
    _add_identify_parser(sub)
    _add_calibrate_parsers(sub)
    _add_rig_parser(sub)
    _add_run_parser(sub)
    _add_log_parser(sub)
    _add_reproduce_parser(sub)
    _add_compare_parser(sub)
    _add_tune_parser(sub)
    return parser


def _add_simulate_parser(sub, *, full: bool) -> None:
    """``mckibben simulate``: one closed-loop run (``full``: with every controller's own flags)."""
    sim = sub.add_parser("simulate", help="simulate one closed-loop run")
    _model_flags(sim, controllers=full)
    _twin_flags(sim)
    sim.add_argument("--method", choices=("hybrid", "moreau"), default="hybrid",
                     help="engine: event-driven hybrid (default) or Moreau-Jean time-stepping")
    sim.add_argument("--json", action="store_true", help="print one JSON object of metrics")
    sim.add_argument("--csv", metavar="PATH", help="write the trajectory as CSV")
    sim.add_argument("--plot", metavar="PATH", help="write a PNG of the run")


def _add_stability_parser(sub, *, full: bool) -> None:
    """``mckibben stability``: the paper's, the linear and (``--simulate``) the simulated gain bounds."""
    stab = sub.add_parser(
        "stability",
        help="gain bounds: the paper's Eq. (17)-(18) (viscous) or (21)-(22) (textile, coulomb), the exact "
             "linearisation, and (--simulate) the simulated bound",
    )
    _model_flags(stab, t_end=60.0, reference=False, twin=False, horizon_of="--simulate", controllers=full)
    stab.add_argument("--simulate", action="store_true",
                      help="also find the largest k_I whose simulated step settles (bisection)")
    stab.add_argument("--band", type=float, default=None,
                      help="settling band of --simulate, fraction of the step (0.02), over the last 25 %% of --t-end")
    stab.add_argument("--json", action="store_true", help="print one JSON object")
    _joint_stability_flags(stab)


def _joint_stability_flags(stab) -> None:
    """``stability --plant joint``: the antagonistic joint's loop (a joint file or preset, P0, angle, load)."""
    j = stab.add_argument_group(
        "antagonistic joint (--plant joint)",
        "bounds on the joint gain k_I in bar/(rad s); --ki is then that gain (the poles at it), --lag the "
        "controller's own lag (0), --period its sampling (the twin: 0.01 s; the ideal joint: continuous)")
    j.add_argument("--plant", choices=("muscle", "joint"), default="muscle",
                   help="the single muscle of Section 2 (default) or the antagonistic joint")
    src = j.add_mutually_exclusive_group()
    src.add_argument("--file", metavar="J.toml", default=None, help="a joint TOML file")
    src.add_argument("--preset", metavar="NAME", default=None, help="a joint preset (laas-elbow)")
    j.add_argument("--p0", type=float, default=None, help="co-contraction pressure P0, bar (2)")
    j.add_argument("--theta", type=float, default=None, help="equilibrium angle, rad (0)")
    j.add_argument("--load-kg", type=float, default=None, help="load at the link, kg (0)")


def _add_sweep_parser(sub, *, full: bool) -> None:
    """``mckibben sweep``: grid or Monte Carlo sweeps of step responses, local or on Dask."""
    swp = sub.add_parser("sweep", help="grid or Monte Carlo sweep of step responses: metrics table + heat maps")
    _model_flags(swp, reference=False, controllers=full)  # every run is a step to --xd
    _twin_flags(swp)
    swp.add_argument("--grid", action="append", default=[], metavar="NAME=A:B:N",
                     help="N evenly spaced values from A to B inclusive (repeatable; e.g. ki=1:100:50)")
    swp.add_argument("--samples", type=int, default=0, help="random draws per grid point (with --dist)")
    swp.add_argument("--dist", action="append", default=[], metavar="NAME=uniform:A:B|normal:MEAN:STD",
                     help="distribution of an uncertain parameter (repeatable)")
    swp.add_argument("--seed", type=int, default=0, help="random seed (0)")
    swp.add_argument("--out", required=True, metavar="DIR", help="output folder (resumable)")
    swp.add_argument("--chunk", type=int, default=500, help="runs per chunk (500)")
    swp.add_argument("--format", choices=("csv", "parquet"), default="csv", help="results table format (csv)")
    ex = swp.add_mutually_exclusive_group()
    ex.add_argument("--scheduler", metavar="tcp://HOST:PORT",
                    help="run on this Dask scheduler (it must answer within 10 s)")
    ex.add_argument("--dask-local", type=int, metavar="N", help="run on a local Dask cluster of N workers")
    swp.add_argument("--no-progress", action="store_true")


def _add_muscle_parser(sub) -> None:
    """``mckibben muscle``: static characteristics of a preset or a muscle file."""
    mus = sub.add_parser("muscle", help="static characteristics of a McKibben muscle (Table 1)")
    msrc = mus.add_mutually_exclusive_group(required=True)
    msrc.add_argument("--preset", choices=("rayon", "plastic", "metal"), help="one of the paper's prototypes")
    msrc.add_argument("--file", metavar="MUSCLE.toml", help="a muscle or rig TOML file")
    mus.add_argument("--pressure-bar", type=float, default=5.0, help="pressure for the force figures, bar (5)")
    mus.add_argument("--json", action="store_true", help="print one JSON object")


_JOINT_PRESETS = ("laas-elbow", "rayon-joint")
"""The shipped joints (``models.joint_presets.JOINT_PRESET_NAMES``; named here so parsing imports no model)."""


def _add_joint_parser(sub) -> None:
    """``mckibben joint static``: torque, stiffness and equilibrium of an antagonistic joint."""
    jnt = sub.add_parser("joint", help="the antagonistic joint: static torque, stiffness, equilibrium")
    jsub = jnt.add_subparsers(dest="joint_cmd", required=True)
    st = jsub.add_parser("static", help="torque and stiffness at an angle and two pressures; --equilibrium")
    src = st.add_mutually_exclusive_group(required=True)
    src.add_argument("--preset", choices=_JOINT_PRESETS, help="a shipped joint")
    src.add_argument("--file", metavar="JOINT.toml", help="a joint TOML file")
    st.add_argument("--p1", type=float, required=True, help="pressure of muscle 1 (raises theta), bar gauge")
    st.add_argument("--p2", type=float, required=True, help="pressure of muscle 2, bar gauge")
    st.add_argument("--theta", type=float, default=0.0, help="joint angle, rad (0)")
    st.add_argument("--equilibrium", action="store_true", help="also the static angle theta_eq where tau = 0")
    st.add_argument("--json", action="store_true", help="print one JSON object")


def _add_identify_parser(sub) -> None:
    """``mckibben identify friction|static``: fits of Eq. (6) or the static model to a CSV."""
    ide = sub.add_parser("identify", help="fit sleeve friction (Eq. 6) or the static model to a CSV")
    isub = ide.add_subparsers(dest="what", required=True)
    fr = isub.add_parser("friction", help="columns t (s), x (m), force_N: fit F_s, F_k, v_k")
    fr.add_argument("data", metavar="DATA.csv")
    fr.add_argument("--mass-kg", type=float, default=None,
                    help="moving mass, kg: subtract m*a from the force (default: inertia neglected)")
    fr.add_argument("--accel-tol", type=float, default=0.05,
                    help="|a| below which the speed counts as constant, m/s^2 (0.05)")
    fr.add_argument("--min-duration", type=float, default=0.1, help="shortest segment, s (0.1)")
    st_ = isub.add_parser("static", help="columns pressure_bar, contraction, force_N: fit r0, alpha0, k")
    st_.add_argument("data", metavar="DATA.csv")
    st_.add_argument("--length", type=float, required=True, help="initial active length l0, m")
    st_.add_argument("--fix", action="append", default=[], metavar="NAME=VALUE",
                     help="hold a measured parameter: r0_m=..., alpha0_deg=... or k=... (repeatable)")
    for q in (fr, st_):
        q.add_argument("--json", action="store_true", help="print one JSON object")
        q.add_argument("--plot", metavar="PNG", help="write a figure of the data and the fit")


def _add_calibrate_parsers(sub) -> None:
    """``mckibben calibrate`` and ``mckibben validate``: the twin fitted to recorded runs, and judged on others."""
    cal = sub.add_parser("calibrate", help="fit the twin (muscle or joint) to recorded runs: simulation-based "
                                           "least squares, 95 %% intervals, a fitted model file")
    cal.add_argument("logs", nargs="*", metavar="LOG",
                     help="run logs (.mlog of `mckibben run`) or CSV with a header (t_s, p1_bar, p2_bar, theta_rad; "
                          "or t_s, x_m, p_cmd_bar[, p_meas_bar])")
    cal.add_argument("--plant", choices=("muscle", "joint"), default=None,
                     help="what the logs record (default: read from the logs' columns)")
    src = cal.add_mutually_exclusive_group()
    src.add_argument("--preset", default=None, help="start from a preset (muscle: rayon, plastic, metal; joint: "
                                                    "laas-elbow, rayon-joint)")
    src.add_argument("--file", default=None, metavar="F.toml", help="start from a model file (a preset's schema)")
    cal.add_argument("--free", default=None, metavar="NAME,...",
                     help="parameters to fit (default: the plant's documented six; see the guide for every name)")
    cal.add_argument("--load-kg", type=float, default=None, help="muscle: the load the logs were run with, kg")
    cal.add_argument("--starts", type=int, default=3, help="starts of the search, 1 to 100 (3)")
    cal.add_argument("--max-evaluations", type=int, default=30, help="residual evaluations per start, 2 to 10000 (30)")
    cal.add_argument("--seed", type=int, default=0, help="seed of the random starts (0)")
    cal.add_argument("--no-pressures", action="store_true", help="fit the output only, even where pressures are logged")
    cal.add_argument("--targets", choices=("paper",), default=None,
                     help="fit to the paper's reported figures instead of logs (with --preset)")
    cal.add_argument("--out", required=True, metavar="FITTED.toml", help="the calibrated model file to write")
    cal.add_argument("--figure", default=None, metavar="PNG",
                     help="measured against simulated, residuals (default: beside --out, same stem)")
    cal.add_argument("--json", action="store_true", help="print one JSON object")
    cal.add_argument("--no-progress", action="store_true", help="no progress bar")
    val = sub.add_parser("validate", help="simulate held-out logs on a calibrated model: errors against the "
                                          "linear baseline")
    val.add_argument("model", metavar="FITTED.toml", help="a model file (calibrated: with its [baseline])")
    val.add_argument("logs", nargs="+", metavar="LOG", help="held-out logs (as for calibrate)")
    val.add_argument("--figure", default=None, metavar="PNG", help="write measured, model and baseline per log")
    val.add_argument("--json", action="store_true", help="print one JSON object (per log and `pooled`)")


def _add_rig_parser(sub) -> None:
    """``mckibben rig serve-sim|status|inject``."""
    rig = sub.add_parser("rig", help="rig utilities: serve the simulated rig, status, fault injection")
    rsub = rig.add_subparsers(dest="rig_cmd", required=True)
    _add_serve_sim_parser(rsub)
    rst = rsub.add_parser("status", help="position, pressure and watchdog of a rig")
    rst.add_argument("rig", metavar="RIG", help="modbus://HOST:PORT or a rig TOML file")
    rst.add_argument("--plant", choices=("muscle", "joint"), default="muscle",
                     help="the register map of modbus://HOST:PORT: one muscle (default) or the joint's")
    rst.add_argument("--json", action="store_true")
    rin = rsub.add_parser("inject", help="inject a fault into the simulated rig server")
    rin.add_argument("rig", metavar="RIG")
    rin.add_argument("fault", choices=("none", "jump", "garbage", "nan", "freeze", "drop", "delay", "override"))
    rin.add_argument("--param", type=int, default=0, help="counts (jump), ms (drop, delay) or raw output (override)")


_MUSCLE_PRESETS = ("rayon", "plastic", "metal")
_SERVED_JOINTS = _JOINT_PRESETS
"""Joints the simulated rig serves: every shipped preset (rig.simulated.joint_plant loads it)."""


def _transport_flags(p: argparse.ArgumentParser, *, port_help: str) -> None:
    """``--transport tcp|rtu``, ``--port``, ``--baud``: Modbus TCP, or Modbus RTU over a serial line."""
    t = p.add_argument_group("transport")
    t.add_argument("--transport", choices=("tcp", "rtu"), default="tcp",
                   help="Modbus TCP (default) or Modbus RTU over a serial line")
    t.add_argument("--port", default=None, help=port_help)
    t.add_argument("--baud", type=int, default=None, help="rtu: baud rate (115200; 8 data bits, no parity, 1 stop)")


def _joint_rig_flags(p: argparse.ArgumentParser, *, device: bool) -> None:
    """``--plant``, ``--p0``, ``--safe-state`` of the rig commands (``device``: the server's own safe state)."""
    p.add_argument("--plant", choices=("twin", "joint"), default="twin",
                   help="one muscle's rig twin (default) or the antagonistic joint (two outputs, an angle)")
    p.add_argument("--preset", choices=_MUSCLE_PRESETS + _SERVED_JOINTS, default=None,
                   help="twin: rayon (default), plastic, metal; joint: laas-elbow (default), rayon-joint")
    p.add_argument("--p0", type=float, default=None, metavar="BAR",
                   help="joint: co-contraction pressure P0, bar (the preset's: laas-elbow 2.1)" + ("; held by --safe-state hold-p0" if device
                                                                         else ""))
    if not device:
        p.add_argument("--p0-schedule", default=None, metavar="T=BAR,...",
                       help="joint: P0 over the run's time instead of --p0 (s=bar pairs, piecewise linear, e.g. "
                            "0=2,5=2,8=3.5): a stiffness command while the controller holds the angle")
    p.add_argument("--safe-state", choices=("vent", "hold-p0"), default=None,
                   help="joint: on a fault or a stop both muscles vent (default: the joint goes limp under "
                        "gravity) or hold P0 on both" + (" (the device's fallback when its watchdog trips; "
                                                        "fixed for the server's life)" if device else ""))


def _add_serve_sim_parser(rsub) -> None:
    """``mckibben rig serve-sim``: the twin (one muscle, or the joint) served over Modbus TCP or RTU."""
    srv = rsub.add_parser("serve-sim", help="serve the twin over Modbus (TCP on loopback, or RTU), in real time")
    _joint_rig_flags(srv, device=True)
    srv.add_argument("--load-kg", type=float, default=None, help="load, kg (twin: 1; joint: 0, at the link)")
    srv.add_argument("--host", default="127.0.0.1", help="tcp: address to bind (127.0.0.1)")
    _transport_flags(srv, port_help="tcp: port (0: any free one, printed); rtu: the serial device (e.g. /dev/ttyUSB0)")
    srv.add_argument("--allow-remote", action="store_true",
                     help="allow binding a non-loopback address (warns: Modbus has no authentication)")
    srv.add_argument("--map", metavar="RIG.toml", default=None,
                     help="register map, watchdog and pressure limit, fixed for the server's life (the preset map)")
    srv.add_argument("--watchdog-ms", type=int, default=None,
                     help="watchdog timeout, ms, 1 to 1000 (the map's, 300)")
    srv.add_argument("--fault-injection", action="store_true",
                     help="expose the fault-injection registers 32-33 (tests only)")


def _add_run_parser(sub) -> None:
    """``mckibben run``: a controller on a rig (one muscle, or the joint), logged, with safety stops."""
    runp = sub.add_parser("run", help="run the controller on a rig, logged, with safety stops")
    runp.add_argument("--rig", default=None, metavar="RIG",
                      help="sim:PRESET (in process), modbus://HOST:PORT, or a rig TOML file (with --transport rtu: "
                           "optional, a rig file whose map to use)")
    runp.add_argument("--reference", default=None,
                      help="as for simulate (twin: step:0.02:0.09, m; joint: step:0:0.5:1, rad)")
    runp.add_argument("--ki", type=float, default=None,
                      help="gain of the integral law, bar/(m s) (default: the preset's); joint: bar/(rad s) (3)")
    from .control.registry import controller_names

    runp.add_argument("--controller", choices=controller_names(), default=None,
                      help="control law: integral (the preset's pressure controller, in bar; default) or any other, "
                           "its command a fraction of the rig's pressure ceiling, sampled at --period "
                           "(default: the --gains file's, else integral)")
    runp.add_argument("--gains", default=None, metavar="FIELD=V,...|GAINS.toml",
                      help="fields of a non-integral --controller, SI units (e.g. k_p=10,k_i=20,k_d=1,t_f=0.02); or "
                           "a gains file of `mckibben tune --out` (its controller and gains, any law but the policy)")
    runp.add_argument("--policy", default=None, metavar="FILE",
                      help="weights file (.npz) of --controller policy; its period must be --period, its p_max_bar "
                           "the rig's full scale")
    _joint_rig_flags(runp, device=False)
    runp.add_argument("--load-kg", type=float, default=None, help="load of an in-process sim: rig, kg (1; joint 0)")
    runp.add_argument("--period", type=float, default=0.01, help="loop period, s (0.01)")
    runp.add_argument("--duration", type=float, default=20.0, help="s (20)")
    runp.add_argument("--log", metavar="DIR", default=None, help="folder for the crash-safe run log")
    runp.add_argument("--max-rate", type=float, default=20.0, help="command rate limit, bar/s (20)")
    runp.add_argument("--observe", type=float, default=None, metavar="S",
                      help="joint: read and log the safe state for S s after the stop (1)")
    _transport_flags(runp, port_help="rtu: the serial device of the rig (e.g. /dev/ttyUSB0)")
    runp.add_argument("--json", action="store_true", help="print the same metrics object as simulate")
    runp.add_argument("--quiet", action="store_true", help="no live progress line")


def _add_log_parser(sub) -> None:
    """``mckibben log show|convert|plot``: read run logs."""
    lg = sub.add_parser("log", help="read run logs")
    lsub = lg.add_subparsers(dest="log_cmd", required=True)
    lshow = lsub.add_parser("show", help="summary of a run log")
    lshow.add_argument("run", metavar="RUN", help="a .mlog file or a folder (its newest log)")
    lshow.add_argument("--json", action="store_true")
    lconv = lsub.add_parser("convert", help="to CSV or Parquet")
    lconv.add_argument("run", metavar="RUN")
    lconv.add_argument("--out", required=True, help="output file (.csv or .parquet)")
    lplot = lsub.add_parser("plot", help="position, reference and command of a run")
    lplot.add_argument("run", metavar="RUN")
    lplot.add_argument("--out", required=True, help="PNG file")


def _add_reproduce_parser(sub) -> None:
    """``mckibben reproduce``: every reproduced figure and report.md."""
    rep = sub.add_parser("reproduce", help="write every reproduced figure and report.md")
    rep.add_argument("--out", default="reproduce-out", help="output folder (reproduce-out)")
    rep.add_argument("--compare", choices=("full", "quick", "none"), default="full",
                     help="the controller comparison section: the whole study, the quick one, or none (full)")
    rep.add_argument("--calibration", choices=("full", "quick", "none"), default="full",
                     help="the section calibrated on the LAAS elbow's logs: the full calibration, the quick one, "
                          "or none (full)")
    rep.add_argument("--no-progress", action="store_true", help="hide the progress bar")


def _add_compare_parser(sub) -> None:
    """``mckibben compare``: the controller comparison (tuning, test matrix) and its report section."""
    cmp_ = sub.add_parser("compare", help="tune every controller alike, run the test matrix, write the report section")
    cmp_.add_argument("--out", required=True, metavar="DIR", help="output folder")
    cmp_.add_argument("--budget", type=int, default=None, help="tuning simulations per contender and plant")
    cmp_.add_argument("--seed", type=int, default=None, help="random seed of the tuning")
    for name, what in (("plants", "plants"), ("contenders", "controllers"), ("tasks", "tasks"),
                       ("conditions", "robustness conditions")):
        cmp_.add_argument(f"--{name}", default=None, metavar="A,B", help=f"{what} to run, comma-separated (all)")
    cmp_.add_argument("--policy", default=None, metavar="F.npz", help="weights of the learned policy contender")
    cmp_.add_argument("--quick", action="store_true", help="a small study (a few plants and tasks)")
    cmp_.add_argument("--json", action="store_true", help="print one JSON object (out, simulations, elapsed, verdict)")
    cmp_.add_argument("--no-progress", action="store_true", help="hide the progress bar")


def _add_tune_parser(sub) -> None:
    """``mckibben tune``: choose a controller's gains offline on a (calibrated) twin."""
    tun = sub.add_parser("tune", help="choose a controller's gains offline on a (calibrated) twin, with a margin")
    src = tun.add_mutually_exclusive_group(required=True)
    src.add_argument("--preset", metavar="NAME",
                     help=f"a muscle ({', '.join(_MUSCLE_PRESETS)}) or joint ({', '.join(_JOINT_PRESETS)}) preset")
    src.add_argument("--file", metavar="F.toml",
                     help="a muscle/rig or joint preset file (a joint file has [joint]), e.g. a calibrated one")
    tun.add_argument("--controller", choices=("integral", "pi", "pid"), default="integral",
                     help="law to tune (default: integral, Eq. (7))")
    tun.add_argument("--load-kg", type=float, default=None,
                     help="muscle: load on the chain, kg (the file's tuning load, else 1); joint: a mass at the "
                          "load arm, kg (the file's)")
    tun.add_argument("--objective", choices=("iae", "t95"), default="iae",
                     help="iae: sum over the step segments of IAE/|step| (default); t95: the slowest segment's t95")
    tun.add_argument("--max-overshoot", type=float, default=0.01,
                     help="largest overshoot on every step segment, a fraction of the step (0.01: 1 %%)")
    tun.add_argument("--reference", default=None,
                     help="steps as for simulate (m; rad on a joint); default: the file's tuning step up and down")
    tun.add_argument("--t-end", type=float, default=None, help="horizon, s, at most 600 (the last change + 8 s)")
    tun.add_argument("--budget", type=int, default=None, help="simulations, even, 8 to 4000 (48)")
    tun.add_argument("--seed", type=int, default=0, help="seed of the optimiser (0)")
    tun.add_argument("--margin", type=float, default=None,
                     help="factor on the loop gains that must still neither diverge nor hunt (1.5)")
    tun.add_argument("--out", metavar="GAINS.toml", default=None, help="write the gains file for run --gains")
    tun.add_argument("--json", action="store_true", help="print one JSON object")


def _plant(args, friction: str | None = None):
    from .models.plant import MusclePlant

    return MusclePlant.from_ratios(
        x_max=args.xmax,
        load_ratio=args.load_ratio,
        mass_ratio=args.mass_ratio,
        friction=friction or args.friction,
        viscous_ratio=args.viscous_ratio,
        fs_ratio=args.fs_ratio,
        fk_ratio=args.fk_ratio,
        vk=args.vk,
    )


def _controller(args, *, period: float | None = None):
    """The controller of ``--controller`` from its flags (class defaults for the rest)."""
    import dataclasses

    from .control.registry import controller_class, make_controller

    params = _controller_params(args)
    cls = controller_class(args.controller)
    for f in dataclasses.fields(cls):
        if f.init and f.name not in params and f.default is dataclasses.MISSING and f.name in _REQUIRED_DEFAULTS:
            params[f.name] = _REQUIRED_DEFAULTS[f.name]
    if period is not None and "period" not in params:
        params["period"] = period
    _require_flags(args.controller, cls, params)
    return make_controller(args.controller, **params)


def _require_flags(name: str, cls, params: dict) -> None:
    """Refuse a missing required field by its flag (``--policy FILE`` of the policy), not by its field."""
    import dataclasses

    from .errors import ParameterError

    flags = {fld: flag for flag, (fld, _) in getattr(cls, "OPTIONS", {}).items()}
    for f in dataclasses.fields(cls):
        if f.init and f.default is dataclasses.MISSING and f.name not in params and f.name in flags:
            raise ParameterError(f"`--{flags[f.name]}` is required with --controller {name}; got none")


def _controller_flag_values(args) -> dict:
    """The chosen controller's flags as given (flag name -> value), with the required defaults filled in."""
    from .control.registry import controller_class

    options = getattr(controller_class(args.controller), "OPTIONS", {})
    params = _controller_params(args)
    out = {}
    for flag, (fld, _) in options.items():
        value = params.get(fld, _REQUIRED_DEFAULTS.get(fld))
        if value is not None:
            out[flag] = value
    return out


def _controller_json(ctl) -> dict:
    """The controller's name and fields (SI; a pressure controller's gain in bar/(m s))."""
    import dataclasses

    params = {f.name: getattr(ctl, f.name) for f in dataclasses.fields(ctl) if f.init}
    return {"name": getattr(ctl, "name", "integral"), "parameters": params}


def _rig(args):
    from .models.presets import load_file, load_preset

    if args.file is not None:
        return load_file(args.file)
    return load_preset(args.preset or "rayon")


def _twin_setup(args):
    from .control.pressure import PressureController
    from .errors import ParameterError

    if args.friction != "viscous":
        raise ParameterError("`--friction` does not apply to --plant twin: its sleeve friction comes from the preset")
    rig = _rig(args)
    plant = rig.plant(args.load_kg)
    if args.controller == "policy":  # its file's period (or --period); its bar commands on this converter's scale
        ctl = _controller(args)
        ctl.check_command_scale(rig.pneumatics.converter.p_max_bar, "the twin's converter full scale")
        return rig, plant, ctl
    if args.controller != "integral":  # any other law commands a fraction of the converter's full scale
        return rig, plant, _controller(args, period=rig.mechanics.period)
    k = args.ki if args.ki is not None else rig.k_i
    if k is None:
        raise ParameterError(f"{rig.source}: no tuned gain in the file; pass --ki (bar/(m s))")
    ctl = PressureController(
        k_i=k,
        p_max_bar=rig.pneumatics.converter.p_max_bar,
        period=args.period if args.period is not None else rig.mechanics.period,
        anti_windup=bool(args.anti_windup),
        lag=0.0 if args.lag is None else args.lag,
    )
    return rig, plant, ctl


def _simulate(args) -> int:
    import warnings

    from .analysis.metrics import segment_metrics
    from .control.reference import AliasingWarning, Step, check_horizon, check_sampling, parse_reference
    from .sim.engine import simulate

    rig, plant, ctl = _simulate_loop(args)
    ref = parse_reference(args.reference) if args.reference is not None else Step(args.xd)
    check_horizon(ref, t_end=args.t_end)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_sampling(ref, dt=args.dt, period=ctl.period)
        res = simulate(plant, ctl, ref, t_end=args.t_end, dt=args.dt, method=args.method)
    out = _simulate_metrics(res, segment_metrics(res, reference=ref), ctl)
    if args.plant == "joint":
        out = _joint_metrics(args, rig, plant, ctl, res, out)
    elif rig is not None:
        out.update(_twin_metrics(args, rig, ctl, res))
    _simulate_files(args, res, rig, ctl)
    _print_simulate(out, as_json=args.json)
    for w in res.warnings:
        print(f"mckibben: warning: {w}", file=sys.stderr)
    for w in caught:
        if issubclass(w.category, AliasingWarning):
            print(f"mckibben: warning: {w.message}", file=sys.stderr)
    return 0


def _simulate_loop(args):
    """``(rig, plant, controller)`` of ``simulate``: the rig twin's or the joint's (``rig`` None for the Section 2
    model; the joint's preset for the joint)."""
    _model_values(args, twin=args.plant != "phenomenological")
    _twin_values(args)
    if args.plant == "twin":
        return _twin_setup(args)
    if args.plant == "joint":
        return _joint_setup(args)
    return None, _plant(args), _controller(args)


def _joint_preset(args):
    """The joint file (``--file``) or preset (``--preset``, default laas-elbow)."""
    from .models.joint_presets import load_joint_file, load_joint_preset

    if args.file is not None:
        return load_joint_file(args.file)
    return load_joint_preset(args.preset or "laas-elbow")


def _joint_setup(args):
    """``(preset, plant, controller)`` on the joint: ``--ki`` of the integral law in bar/(rad s), no controller
    lag unless ``--lag`` (the pressure lag is the transmission's), sampled at the twin's period or at ``--dt``."""
    import dataclasses

    from .errors import ParameterError
    from .models.mckibben import BAR

    if args.friction != "viscous":
        raise ParameterError("`--friction` does not apply to --plant joint: the joint file's [friction] sets it")
    preset = _joint_preset(args)
    plant = preset.plant(p0_bar=args.p0, load_kg=args.load_kg, pressure=args.pressure)
    if getattr(args, "p0_schedule", None) is not None:
        plant = dataclasses.replace(plant, schedule=_p0_schedule(args.p0_schedule))
    if args.controller == "integral" and args.ki is not None:
        from ._validate import validate_positive

        validate_positive("--ki", args.ki, "bar/(rad s)")  # the joint's unit, refused before it is converted
    ctl = _controller(args)
    if args.controller == "integral":
        k = args.ki if args.ki is not None else getattr(preset, "k_i", None)
        if k is None:
            raise ParameterError(f"{preset.source}: no tuned gain in the joint file; pass --ki (bar/(rad s))")
        from ._validate import validate_positive

        k = validate_positive("--ki", k, "bar/(rad s)")
        ctl = dataclasses.replace(ctl, k_i=plant.controller_gain(k * BAR), lag=0.0 if args.lag is None else args.lag)
    return preset, plant, ctl


def _simulate_metrics(res, segs, ctl) -> dict:
    """The metrics object of ``simulate`` (SI units: m, s, %), before the twin's own entries."""
    # The top-level step numbers are those of the last step, from its own change; `segments` has them all.
    met = segs.last_step
    return {
        "final_x_m": float(res.x[-1]),
        "max_x_m": float(res.x.max()),
        "overshoot_pct": met.overshoot_pct if met else None,
        "t95_s": met.t95_s if met else None,
        "steady_state_error_m": met.steady_state_error_m if met else None,
        "tracking_error_min_m": float((res.x_ref - res.x).min()),
        "tracking_error_max_m": float((res.x_ref - res.x).max()),
        "saturated": res.saturated,
        "limit_contact": res.limit_contact,
        "settled": met.settled if met else None,
        "stick_slip_transitions": res.stick_slip_transitions,
        "diverged": res.diverged,
        "counters": res.counters,
        "warnings": list(res.warnings),
        "method": res.method,
        "controller": _controller_json(ctl),
        "step_segment": met.index if met else None,
        "segments": segs.as_dicts(),
        "segment_summary": segs.summary.as_dict(),
    }


def _twin_metrics(args, rig, ctl, res) -> dict:
    """The rig twin's entries of ``simulate``: preset, load (kg), the integral gain (bar/(m s)), pressures (bar)."""
    p = res.extras["p_muscle_bar"]
    return dict(
        plant="twin",
        preset=rig.name,
        load_kg=args.load_kg,
        **({"k_i_bar_per_m_s": ctl.k_i} if args.controller == "integral" else {}),
        final_pressure_bar=float(p[-1]),
        max_pressure_bar=float(p.max()),
    )


def _rad_keys(obj):
    """The metrics with lengths renamed to angles (``*_m`` -> ``*_rad``): on a joint the position is an angle."""
    if isinstance(obj, dict):
        return {(k[:-2] + "_rad" if k.endswith("_m") else k): _rad_keys(v) for k, v in obj.items()}
    if isinstance(obj, list):
        return [_rad_keys(v) for v in obj]
    return obj


def _p0_schedule(text: str) -> tuple:
    """``--p0-schedule 0=1,4=1,8=4`` -> ((t_s, P0_Pa), ...)."""
    from .errors import ParameterError
    from .models.mckibben import BAR

    try:
        pairs = [item.split("=") for item in text.split(",")]
        return tuple((float(t), float(p) * BAR) for t, p in pairs)
    except ValueError:
        raise ParameterError(f"`--p0-schedule` must look like T=BAR,T=BAR,... (s, bar); got {text!r}") from None


def _joint_metrics(args, preset, plant, ctl, res, out) -> dict:
    """The joint's ``simulate`` object: the muscle's metrics in rad, then the joint's own entries (bar, kg, N m)."""
    from .models.mckibben import BAR

    out = _rad_keys(out)
    p1, p2 = res.extras["p1_bar"], res.extras["p2_bar"]
    out.update(
        plant="joint",
        preset=preset.name,
        pressure_model="twin" if plant.twin else "lag",
        p0_bar=float(plant.p0_at(0.0)) / BAR,
        **({"p0_schedule_bar": [[t, p / BAR] for t, p in plant.p0_schedule]} if len(plant.p0_schedule) > 1 else {}),
        load_kg=plant.joint.load_mass,
        **({"k_i_bar_per_rad_s": plant.joint_gain(ctl.k_i) / BAR} if args.controller == "integral" else {}),
        final_p1_bar=float(p1[-1]),
        final_p2_bar=float(p2[-1]),
        max_pressure_bar=float(max(p1.max(), p2.max())),
        stiffness_final_Nm_per_rad=float(plant.joint.stiffness(res.x[-1], p1[-1] * BAR, p2[-1] * BAR)),
    )
    return out


def _simulate_files(args, res, rig, ctl) -> None:
    """Write the trajectory CSV (``--csv``) and the figure (``--plot``) of ``simulate``."""
    if args.csv is not None:
        res.to_csv(args.csv)
    if args.plot is not None:
        from .report.figures import plot_result

        gains = ", ".join(f"{k} = {v:g}" for k, v in _controller_json(ctl)["parameters"].items()
                          if k.startswith("k_") and isinstance(v, float))
        label = f"{args.plant + ' ' + rig.name if rig else args.friction}, {_controller_json(ctl)['name']}: {gains}"
        plot_result(res, args.plot, title=label)


def _print_simulate(out: dict, *, as_json: bool) -> None:
    """Print the metrics of ``simulate``: one JSON object, or one line per entry and per segment."""
    if as_json:
        print(json.dumps(out))
        return
    for k, v in out.items():
        if k not in ("counters", "segments"):
            print(f"{k:24s} {v}")
    for d in out["segments"]:
        print("segment " + " ".join(f"{k}={v:.4g}" if isinstance(v, float) else f"{k}={v}" for k, v in d.items()))


def _sweep(args) -> int:
    import numpy as np

    from .errors import ParameterError
    from .experiments.sweep import SweepSpec, parse_dist, parse_grid, run_sweep

    _model_values(args, twin=args.plant != "phenomenological")
    _twin_values(args)
    if args.plant != "phenomenological" and args.controller != "integral":
        raise ParameterError(f"`--controller` must be integral for a {args.plant} sweep: it runs the integral law")
    if args.plant != "phenomenological" and (args.lag is not None or args.anti_windup):
        raise ParameterError(f"`--lag`/`--anti-windup` do not apply to a {args.plant} sweep")
    if args.chunk < 1:
        raise ParameterError(f"`--chunk` must be >= 1; got {args.chunk}")
    grids = {}
    for g in args.grid:
        name, vals = parse_grid(g)
        if name in grids:
            raise ParameterError(f"`--grid {name}` given twice")
        grids[name] = vals.tolist()
    dists = {}
    for d in args.dist:
        name, kind, a, b = parse_dist(d)
        dists[name] = (kind, a, b)
    if not grids and not dists:
        raise ParameterError("`sweep` needs at least one --grid or --dist")
    if args.plant == "twin":
        base = {"ki": args.ki, "period": args.period, "xd": args.xd, "load-kg": args.load_kg,
                "preset": args.preset, "file": args.file}
    elif args.plant == "joint":
        base = {"ki": args.ki, "period": args.period, "xd": args.xd, "load-kg": args.load_kg, "p0": args.p0,
                "pressure": args.pressure, "preset": args.preset, "file": args.file}
    else:
        base = {"xd": args.xd, "xmax": args.xmax, "load-ratio": args.load_ratio,
                "mass-ratio": args.mass_ratio, "viscous-ratio": args.viscous_ratio, "fs-ratio": args.fs_ratio,
                "fk-ratio": args.fk_ratio, "vk": args.vk, "friction": args.friction,
                "controller": args.controller, **_controller_flag_values(args)}
    spec = SweepSpec(plant=args.plant, base=base, grids=grids, dists=dists, samples=args.samples, seed=args.seed,
                     t_end=args.t_end, dt=args.dt, chunk=args.chunk)
    executor = "dask" if (args.scheduler is not None or args.dask_local is not None) else "local"
    res = run_sweep(spec, args.out, executor=executor, scheduler=args.scheduler,
                    dask_workers=2 if args.dask_local is None else args.dask_local,
                    progress=not args.no_progress, fmt=args.format)
    n = len(res.table["run"])
    if res.damaged_chunks:
        print(f"mckibben: warning: {res.damaged_chunks} damaged chunk(s) in {args.out} computed again", file=sys.stderr)
    print(f"{n} runs ({res.computed_chunks} chunks computed, {res.reused_chunks} reused) in {res.elapsed_s:.1f} s; "
          f"settled {np.nanmean(res.table['settled']) * 100:.1f} %")
    from .report.figures import sweep_figures

    for f in [*res.files, *sweep_figures(res.table, spec, res.out_dir)]:
        print(f"wrote {f}")
    return 0


def _muscle(args) -> int:
    from ._validate import validate_positive
    from .models.mckibben import BAR

    rig = _rig(args)
    m = rig.muscle
    p = validate_positive("--pressure-bar", args.pressure_bar, "bar") * BAR  # named as given, not in Pa
    out = {
        "name": rig.name,
        "source": rig.source,
        "length_m": m.length,
        "radius_m": m.radius,
        "braid_angle_deg": m.braid_angle_deg,
        "k": m.k,
        "a": m.a,
        "b": m.b,
        "f_max_5bar_N": m.f_max(5.0 * BAR),
        "pressure_bar": args.pressure_bar,
        "f_max_N": m.f_max(p),
        "max_contraction": m.eps_max,
        "x_max_m": m.x_max,
        "rest_volume_m3": m.rest_volume(),
        "volume_at_max_contraction_m3": float(m.volume(m.eps_max)),
        "friction_fs_5bar_N": rig.friction.f_s,
        "friction_fk_5bar_N": rig.friction.f_k,
        "friction_vk_m_per_s": rig.friction.v_k,
        "bladder_stiffness_N_per_m": rig.bladder_stiffness,
        "k_i_bar_per_m_s": rig.k_i,
        "paper_k_i": rig.paper_k_i,
    }
    if args.json:
        print(json.dumps(_finite(out), allow_nan=False))
    else:
        for k, v in out.items():
            print(f"{k:30s} {v}")
    return 0


def _joint_cmd(args) -> int:
    """``joint static``: torque (N m) and stiffness (N m/rad) at --theta, --p1, --p2; --equilibrium: theta_eq."""
    from ._validate import validate_interval
    from .models.joint_presets import load_joint_file, load_joint_preset
    from .models.mckibben import BAR

    preset = load_joint_preset(args.preset) if args.preset else load_joint_file(args.file)
    j, top = preset.joint, preset.p_max_bar
    p1 = validate_interval("--p1", args.p1, 0.0, top, unit="bar (0 to the joint's max_bar)") * BAR
    p2 = validate_interval("--p2", args.p2, 0.0, top, unit="bar (0 to the joint's max_bar)") * BAR
    lo, hi = j.theta_range
    theta = validate_interval("--theta", args.theta, lo, hi, unit="rad (the joint's range of motion)")
    out = {"name": preset.name, "source": preset.source, "p1_bar": args.p1, "p2_bar": args.p2,
           "theta_rad": theta, "torque_Nm": float(j.torque(theta, p1, p2)),
           "stiffness_Nm_per_rad": float(j.stiffness(theta, p1, p2)), "theta_min_rad": lo, "theta_max_rad": hi}
    if args.equilibrium:
        out["theta_eq_rad"] = j.equilibrium(p1, p2)
        out["stiffness_at_eq_Nm_per_rad"] = float(j.stiffness(out["theta_eq_rad"], p1, p2))
    if args.json:
        print(json.dumps(_finite(out), allow_nan=False))
    else:
        for k, v in out.items():
            print(f"{k:28s} {v}")
    return 0


def _identify(args) -> int:
    import warnings

    from .analysis import identification as idf

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", idf.IdentificationWarning)
        if args.what == "friction":
            cols = idf.read_columns(args.data, ("t", "x", "force_N"), time_column="t")
            fit = idf.fit_friction(cols["t"], cols["x"], cols["force_N"], mass_kg=args.mass_kg,
                                   accel_tol=args.accel_tol, min_duration=args.min_duration)
            if args.plot is not None:
                from .report.figures import plot_friction_fit

                plot_friction_fit(fit, args.plot)
        else:
            cols = idf.read_columns(args.data, ("pressure_bar", "contraction", "force_N"))
            fit = idf.fit_static(cols["pressure_bar"], cols["contraction"], cols["force_N"],
                                 length_m=args.length, fix=args.fix)
            if args.plot is not None:
                from .report.figures import plot_static_fit

                plot_static_fit(fit, cols, args.plot)
    out = fit.as_dict()
    if args.json:
        print(json.dumps(_finite(out), allow_nan=False))
    else:
        for k, v in out.items():
            if k != "warnings":
                print(f"{k:24s} {v}")
    for w in caught:
        print(f"mckibben: warning: {w.message}", file=sys.stderr)
    return 0


def _stability(args) -> int:
    from .analysis import stability as st

    if args.plant == "joint":
        return _joint_stability(args)
    _joint_flags_unused(args)
    _model_values(args, twin=False)
    _stability_horizon(args)
    plant = _plant(args)
    ctl = _controller(args)
    x_d = args.xd
    lin = st.linearise(plant, ctl, x_d)
    out = _stability_report(st, plant, ctl, x_d, lin, integral=args.controller == "integral")
    if args.simulate:
        out.update(_simulated_bound(args, plant, ctl, x_d))
    if args.json:
        print(json.dumps(_finite(out), allow_nan=False))
    else:
        for k, v in out.items():
            if k not in ("simulated", "poles", "damping_ratios"):
                print(f"{k:28s} {v}")
        print(f"{'poles':28s} " + ", ".join(f"{p:.6g}" for p in lin.poles))
    return 0


_JOINT_FLAGS = (("--file", "file"), ("--preset", "preset"), ("--p0", "p0"), ("--theta", "theta"),
                ("--load-kg", "load_kg"))


def _joint_flags_unused(args) -> None:
    """Refuse the joint's flags on the muscle's ``stability`` (they would be ignored)."""
    from .errors import ParameterError

    for flag, name in _JOINT_FLAGS:
        if getattr(args, name) is not None:
            raise ParameterError(f"`{flag}` needs --plant joint; got --plant {args.plant}")


def _joint_stability(args) -> int:
    """``stability --plant joint``: the joint's bounds on k_I, bar/(rad s) (issue 14, section 3)."""
    from .analysis import joint_stability as js

    plant, theta = _stability_joint_setup(args)
    ctl = _stability_joint_controller(args)
    ch = js.joint_characteristic(plant, theta)
    lin = js.ki_max_linear(plant, theta, controller=ctl)
    out = _joint_stability_report(plant, ch, lin, js.loop_period(plant, controller=ctl))
    if args.ki is not None:
        from ._validate import validate_positive

        ln = js.linearise_joint(plant, theta, k_i=validate_positive("--ki", args.ki, "bar/(rad s)") * 1e5,
                                controller=ctl)
        out.update(k_i_bar_per_rad_s=args.ki, stable_linear=ln.stable, poles_domain="z" if ln.sampled else "s",
                   poles=[[float(p.real), float(p.imag)] for p in ln.poles])
    if args.simulate:
        crit = js.GrowthCriterion(t_end=6.0 if args.t_end is None else args.t_end,
                                  dt=1e-3 if args.dt is None else args.dt)
        b = js.ki_max_simulated(plant, theta, controller=ctl, criterion=crit)
        out.update(ki_max_simulated=b.ki_max / 1e5, simulated_runs=len(b.runs), simulated_criterion=(
            f"a {crit.step:g} rad step shrinks (peak-to-peak, last third of {crit.t_end:g} s against the middle)"))
    if args.json:
        print(json.dumps(_finite(out), allow_nan=False))
    else:
        for k, v in out.items():
            print(f"{k:28s} {v}")
    return 0


def _stability_joint_setup(args):
    """``(plant, theta)`` of ``stability --plant joint``: the joint file or preset at ``--p0``, ``--load-kg``."""
    from .errors import ParameterError
    from .models.joint_presets import load_joint_file, load_joint_preset

    for name in _MODEL_DEFAULTS:
        if getattr(args, name) is not None:
            flag = "--" + name.replace("_", "-")
            raise ParameterError(f"`{flag}` does not apply to --plant joint: the joint file sets the muscle")
    if args.band is not None:
        raise ParameterError("`--band` does not apply to --plant joint: its simulated bound asks that a step shrinks")
    for flag, name in (("--t-end", "t_end"), ("--dt", "dt")):
        if getattr(args, name) is not None and not args.simulate:
            raise ParameterError(f"`{flag}` applies only with --simulate (the simulated bound)")
    spec = load_joint_file(args.file) if args.file is not None else load_joint_preset(args.preset or "laas-elbow")
    plant = spec.plant(p0_bar=2.0 if args.p0 is None else args.p0,
                       load_kg=0.0 if args.load_kg is None else args.load_kg)
    return plant, 0.0 if args.theta is None else args.theta


def _stability_joint_controller(args):
    """The integral law on the joint: no lag of its own unless ``--lag``; ``--period`` samples it."""
    from .control.integral import IntegralController
    from .errors import ParameterError

    if args.controller != "integral":
        raise ParameterError(f"`--controller` must be integral for --plant joint; got {args.controller}")
    params = _controller_params(args)
    params.pop("k_i", None)  # --ki is the joint's gain, bar/(rad s): the bounds scan it
    params.setdefault("lag", 0.0)
    return IntegralController(k_i=1.0, **params)


def _joint_stability_report(plant, ch, lin: float, period) -> dict:
    """The object of ``stability --plant joint``: bounds in bar/(rad s), the quartic, the operating point.

    References
    ----------
    Tondu 2014, Section 2.3 (Routh-Hurwitz), Section 4.
    """
    bar = 1e5
    return {
        "plant": "joint",
        "twin": plant.twin,
        "theta_rad": ch.theta,
        "p0_bar": float(plant.p0_at(0.0)) / bar,
        "load_kg": plant.joint.load_mass,
        "p1_bar": ch.p1 / bar,
        "p2_bar": ch.p2 / bar,
        "period_s": period,
        "ki_unit": "bar/(rad s)",
        "ki_max_linear": lin / bar,
        "ki_max_linear_label": "exact linearisation of the simulated loop" + (
            f", sampled at {period:g} s" if period is not None else ", continuous"),
        "ki_max_closed_form": ch.ki_max / bar,
        "ki_max_closed_form_label": (
            "ideal joint, Routh-Hurwitz closed form: pressures through a first-order lag T"
            + (" (the twin's converter time constant; orifices neglected)" if plant.twin else "")
            + ", continuous integral"),
        "characteristic_coefficients": ch.coefficients(bar).tolist(),
        "characteristic_label": "I T s^4 + (I + c T) s^3 + (c + S T) s^2 + S s + B k_I: the last entry is B "
                                "per bar/(rad s) of k_I (N m/bar)",
        "stiffness_Nm_per_rad": ch.stiffness,
        "torque_gain_Nm_per_bar": ch.torque_gain * bar,
        "damping_Nms_per_rad": ch.damping,
        "inertia_kg_m2": ch.inertia,
        "lag_s": ch.lag,
    }


def _stability_horizon(args) -> None:
    """Refuse ``--t-end``/``--band``/``--dt`` without ``--simulate``; fill in their defaults (60 s, 0.02, 1 ms)."""
    from .errors import ParameterError

    for name, default in (("t_end", 60.0), ("band", 0.02), ("dt", 1e-3)):
        if getattr(args, name) is not None and not args.simulate:
            raise ParameterError(f"`--{name.replace('_', '-')}` applies only with --simulate (the simulated bound)")
        if getattr(args, name) is None:
            setattr(args, name, default)


def _stability_report(st, plant, ctl, x_d: float, lin, *, integral: bool) -> dict:
    """The object of ``stability`` (``st``: the stability module): the loop, the bounds (1/(m s)), the poles.

    ``x_d`` in m; ``integral``: the integral law, whose loop has the paper's cubic.

    References
    ----------
    Tondu 2014, Section 2.3, Eq. (13), (17), (18), (21), (22).
    """
    import dataclasses

    return {
        "friction": plant.damping.name,
        "x_d_m": x_d,
        "controller": _controller_json(ctl),
        "k_i": getattr(ctl, "k_i", None),
        "lag_s": getattr(ctl, "lag", None),
        "lag_on": getattr(ctl, "lag_on", None),
        "period_s": ctl.period,
        "u_d": lin.u_d,
        **_paper_bounds(st, plant, x_d),
        "gain": ctl.GAIN,
        "gain_max_linear": st.gain_max_linear(plant, ctl, x_d),
        "ki_max_linear": st.ki_max_linear(plant, ctl, x_d) if hasattr(ctl, "k_i") else None,
        "ki_max_linear_no_lag": (st.ki_max_linear(plant, dataclasses.replace(ctl, lag=0.0), x_d)
                                 if hasattr(ctl, "k_i") and hasattr(ctl, "lag") else None),
        "ki_max_simulated": None,
        "stable_linear": lin.stable,
        "states": list(lin.states),
        "poles_domain": "z" if lin.sampled else "s",
        "poles": [[float(p.real), float(p.imag)] for p in lin.poles],
        "damping_ratios": [float(z) for z in lin.damping_ratios],
        # The paper's cubic is the integral loop's (Eq. (13)); other laws have no paper polynomial.
        "paper_polynomial": st.paper_polynomial(plant, ctl.k_i, x_d).tolist() if integral else None,
        "paper_routh_hurwitz_stable": (st.routh_hurwitz(st.paper_polynomial(plant, ctl.k_i, x_d))
                                       if integral else None),
    }


def _simulated_bound(args, plant, ctl, x_d: float) -> dict:
    """The entries of ``stability --simulate``: the largest settling k_I, 1/(m s), and how the search went."""
    import dataclasses

    from .analysis import simbound

    crit = simbound.SettlingCriterion(t_end=args.t_end, band=args.band, dt=args.dt)
    b = simbound.ki_max_simulated(plant, ctl, x_d, criterion=crit)
    ff = b.first_failure
    return {
        "ki_max_simulated": b.ki_max,
        "simulated": {
            "ki_fail": b.ki_fail,
            "runs": len(b.runs),
            "non_monotone": b.non_monotone,
            "criterion": dataclasses.asdict(crit),
            "first_failure": None if ff is None else dataclasses.asdict(ff),
        },
    }


def _paper_bounds(st, plant, x_d: float) -> dict:
    """The paper's closed-form bounds that apply to the plant's friction law, 1/(m s) (Section 2.3).

    Eq. (17)-(18) are derived for viscous damping, Eq. (21)-(22) for the textile (stiction) law, which
    the Coulomb law is with F_k = F_s; no closed form covers the undamped plant.

    References
    ----------
    Tondu 2014, Eq. (17), (18), (21), (22).
    """
    law = plant.damping.name
    if law == "viscous":
        return {"paper_bounds": "Eq. (17)-(18), viscous damping",
                "ki_max_eq17": st.ki_max_eq17(plant, x_d), "ki_lim_eq18": st.ki_lim_eq18(plant)}
    if law in ("textile", "coulomb"):
        return {"paper_bounds": f"Eq. (21)-(22), textile friction{' with F_k = F_s' if law == 'coulomb' else ''}",
                "ki_max_eq21": st.ki_max_eq21(plant, x_d), "ki_lim_eq22": st.ki_lim_eq22(plant)}
    return {"paper_bounds": "none: Eq. (17)-(18) need viscous damping, Eq. (21)-(22) textile friction"}


def _finite(o):
    """JSON has no infinities: a bound not found (inf) or an error that diverged becomes null."""
    if isinstance(o, dict):
        return {k: _finite(v) for k, v in o.items()}
    if isinstance(o, (list, tuple)):
        return [_finite(v) for v in o]
    if isinstance(o, float) and not math.isfinite(o):
        return None
    return o


def _quiet_pymodbus() -> None:
    """pymodbus logs every refused or dropped connection; the CLI reports failures itself."""
    import logging

    logging.getLogger("pymodbus").setLevel(logging.CRITICAL)


def _rig_cmd(args) -> int:
    _quiet_pymodbus()
    if args.rig_cmd == "serve-sim":
        return _serve_sim(args)
    return _rig_client(args)


def _rig_preset(args, joint: bool) -> None:
    """Fill in ``--preset``: a joint's is the one ``--rig sim:NAME`` names (they must agree), else the default."""
    from .errors import ParameterError

    spec = getattr(args, "rig", None) or ""
    if joint and spec.startswith("sim:") and spec[4:]:
        name = spec[4:]
        if name not in _SERVED_JOINTS:
            raise ParameterError(f"`--rig sim:{name}` must name a joint preset ({', '.join(_SERVED_JOINTS)}) for "
                                 f"--plant joint; got {name!r}")
        if args.preset in _SERVED_JOINTS and args.preset != name:  # a muscle preset: refused by the caller
            raise ParameterError(f"`--preset {args.preset}` must be the joint `--rig sim:{name}` names, or be left out")
        args.preset = args.preset or name
    if args.preset is None:
        args.preset = _SERVED_JOINTS[0] if joint else "rayon"


def _rig_values(args, *, server: bool) -> None:
    """Refuse the rig flags that do not apply to the chosen plant and transport; fill in the defaults."""
    from .errors import ParameterError

    joint = args.plant == "joint"
    _rig_preset(args, joint)
    if (args.preset in _SERVED_JOINTS) != joint:
        kind = "joint" if args.preset in _SERVED_JOINTS else "muscle"
        raise ParameterError(f"`--preset {args.preset}` is a {kind} preset; got --plant {args.plant} "
                             f"({' or '.join(_SERVED_JOINTS) if joint else 'rayon, plastic or metal'} expected)")
    joint_flags = (("--p0", args.p0), ("--safe-state", args.safe_state), ("--observe", getattr(args, "observe", None)),
                   ("--p0-schedule", getattr(args, "p0_schedule", None)))
    if not joint:
        for flag, value in joint_flags:
            if value is not None:
                raise ParameterError(f"`{flag}` needs --plant joint; got --plant {args.plant}")
    else:
        if args.p0 is None:  # the preset's P0, bar
            from .models.joint_presets import load_joint_preset
            from .models.mckibben import BAR

            args.p0 = load_joint_preset(args.preset).p0 / BAR
        args.safe_state = args.safe_state or "vent"
        if hasattr(args, "observe"):
            args.observe = 1.0 if args.observe is None else args.observe
    if args.load_kg is None:
        args.load_kg = 0.0 if joint else 1.0
    if args.transport == "tcp":
        if args.baud is not None:
            raise ParameterError("`--baud` needs --transport rtu")
        if not server and args.port is not None:
            raise ParameterError("`--port` of `run` names a serial device (--transport rtu); a TCP rig's port is "
                                 "in --rig modbus://HOST:PORT")
    else:
        if not args.port:
            raise ParameterError("`--port` must name the serial device (e.g. /dev/ttyUSB0) for --transport rtu")
        args.baud = 115200 if args.baud is None else args.baud


def _server_map(args):
    """The register map ``serve-sim`` serves: ``--map`` or the preset map, with its watchdog and transport."""
    import dataclasses

    from .errors import ParameterError
    from .rig.regmap import JointRegisterMap, load_register_map

    joint = args.plant == "joint"
    regmap = load_register_map(args.map, preset="joint" if joint else "coupler")
    if joint != isinstance(regmap, JointRegisterMap):
        raise ParameterError(f"`--map` must be a {'joint map (with [analog_output_2])' if joint else 'one-muscle map'}"
                             f" for --plant {args.plant}; got {args.map}")
    if args.watchdog_ms is not None:
        regmap = dataclasses.replace(regmap, wd_timeout_ms=args.watchdog_ms)
    if args.transport == "rtu":
        regmap = dataclasses.replace(regmap, transport="rtu", serial_port=args.port, baudrate=args.baud)
    return regmap


def _tcp_port(text) -> int:
    """``serve-sim --port`` for TCP: a whole number in [0, 65535] (0: any free port)."""
    from .errors import ParameterError

    try:
        port = int(text) if text is not None else 0
    except ValueError:
        raise ParameterError(f"`--port` must be a whole number in [0, 65535] for --transport tcp; got {text!r}") from None
    return port  # its range is checked where the server binds (`port` must be ... [0, 65535])


def _serve_sim(args) -> int:
    """``mckibben rig serve-sim``: serve the preset's twin (or joint) until SIGINT or SIGTERM."""
    import asyncio
    import signal

    _rig_values(args, server=True)
    regmap = _server_map(args)
    port = _tcp_port(args.port) if args.transport == "tcp" else 0
    common = dict(host=args.host, port=port, allow_remote=args.allow_remote, fault_injection=args.fault_injection)
    if args.plant == "joint":
        from .rig.server import SimJointServer
        from .rig.simulated import joint_plant

        plant = joint_plant(args.preset, p0_bar=args.p0, load_kg=args.load_kg)
        server = SimJointServer(plant, regmap, safe_state=args.safe_state, p0_bar=args.p0, **common)
    else:
        from .models.presets import load_preset
        from .rig.server import SimRigServer

        server = SimRigServer(load_preset(args.preset).plant(args.load_kg), regmap, **common)

    def ready(host, port):
        if server.remote_warning():
            print(f"mckibben: warning: {server.remote_warning()}", file=sys.stderr, flush=True)
        if args.fault_injection:
            print("mckibben: note: fault injection is on (registers 32-33 writable by any client)",
                  file=sys.stderr, flush=True)
        if args.plant == "joint":
            print(f"mckibben: note: safe state {args.safe_state}" + (f" at {args.p0:g} bar" if args.safe_state ==
                  "hold-p0" else " (both muscles vent)"), file=sys.stderr, flush=True)
        where = regmap.where if args.transport == "rtu" else f"{host}:{port}"
        print(f"mckibben-sim listening on {where}", flush=True)

    async def main():
        stop = asyncio.Event()
        loop = asyncio.get_running_loop()
        for sig in (signal.SIGINT, signal.SIGTERM):
            loop.add_signal_handler(sig, stop.set)
        await server.serve(on_ready=ready, stop=stop)

    asyncio.run(main())
    return 0


def _rig_client(args) -> int:
    """``mckibben rig status|inject``: a side connection to a Modbus rig."""
    from .rig.modbus import ModbusRig
    from .rig.regmap import parse_rig_url

    if args.rig.startswith("sim:"):
        from .errors import ParameterError

        raise ParameterError("`rig status`/`rig inject` need a Modbus rig (modbus://HOST:PORT or a rig file)")
    # A side connection: it neither feeds the watchdog nor vents on close.
    if getattr(args, "plant", "muscle") == "joint":
        from .rig.modbus import ModbusJointRig
        from .rig.regmap import JOINT_MAP

        rig = ModbusJointRig(parse_rig_url(args.rig, preset=JOINT_MAP), configure_watchdog=False)
    else:
        rig = ModbusRig(parse_rig_url(args.rig), configure_watchdog=False)
    with rig:
        if args.rig_cmd == "status":
            out = rig.status()
            print(json.dumps(_finite(out)) if args.json else
                  "\n".join(f"{k:14s} {v}" for k, v in out.items()))
        else:
            from .rig.server import FAULT_CODES

            rig.inject(FAULT_CODES[args.fault], args.param)
            print(f"injected {args.fault} (param {args.param})")
    return 0


def _rig_controller(args, preset, pressure_controller):
    """The controller of ``mckibben run``: the preset's pressure controller, or a registry law from ``--gains``."""
    from .control.registry import make_controller
    from .errors import ParameterError

    if args.controller == "policy" or args.policy is not None:
        return _run_policy(args)
    if args.gains_file is not None:
        return args.gains_file.controller(args.period)
    if args.controller == "integral":
        if args.gains is not None:
            raise ParameterError("`--gains` applies to a non-integral --controller; the integral law takes --ki")
        return pressure_controller.from_preset(preset, args.ki)
    if args.ki is not None:
        raise ParameterError(f"`--ki` is the integral law's (bar/(m s)); give --gains k_i=... for {args.controller}")
    return make_controller(args.controller, **_gains(args.gains), period=args.period)


def _run_policy(args):
    """``mckibben run --controller policy --policy FILE``: the policy at its file's period (which must be --period)."""
    from .control.registry import make_controller
    from .errors import ParameterError

    if args.controller != "policy":
        raise ParameterError(f"`--policy` applies to --controller policy; got --controller {args.controller}")
    for flag, value in (("--gains", args.gains), ("--ki", args.ki)):
        if value is not None:
            raise ParameterError(f"`{flag}` does not apply to --controller policy (its weights are in --policy FILE)")
    if args.policy is None:
        raise ParameterError("`--policy` is required with --controller policy; got none")
    ctl = make_controller("policy", policy=args.policy)
    if not math.isclose(ctl.period, args.period, rel_tol=1e-9):
        raise ParameterError(f"`--period` must be the policy's training period {ctl.period:g} s (its file's `period`: "
                             f"its velocity and increments are per period); got {args.period:g}")
    rate = ctl.net.max_rate_bar_per_s
    if rate is not None and args.max_rate < rate:
        raise ParameterError(f"`--max-rate` must be at least the policy's rate limit {rate:g} bar/s (a lower one "
                             f"would write commands other than those the policy sees as p_cmd); got {args.max_rate:g}")
    return ctl


def _open_run_rig(args):
    """The rig of ``mckibben run``: in process, Modbus TCP (``--rig``) or Modbus RTU (``--transport rtu``)."""
    import dataclasses

    from .errors import ParameterError
    from .rig import ModbusJointRig, ModbusRig, SimulatedJointRig, joint_plant, open_rig
    from .rig.regmap import JointRegisterMap, load_register_map, parse_rig_url

    joint, spec = args.plant == "joint", args.rig
    if args.transport == "tcp":
        if not spec:
            raise ParameterError("`--rig` is required: sim:PRESET, modbus://HOST:PORT or a rig TOML file")
        if not joint:
            return open_rig(spec, load_kg=args.load_kg)
        if spec.startswith("sim:"):
            plant = joint_plant(args.preset, p0_bar=args.p0, load_kg=args.load_kg)  # the one sim: names
            return SimulatedJointRig(plant, safe_state=args.safe_state, p0_bar=args.p0)
        regmap = parse_rig_url(spec, preset="joint")
    else:
        if spec and spec.startswith(("sim:", "modbus://")):
            raise ParameterError(f"`--rig` with --transport rtu must be a rig TOML file (or none: the preset map); "
                                 f"got {spec!r}")
        regmap = dataclasses.replace(load_register_map(spec, preset="joint" if joint else "coupler"),
                                     transport="rtu", serial_port=args.port, baudrate=args.baud)
    if joint != isinstance(regmap, JointRegisterMap):
        raise ParameterError(f"`--rig` must name a {'joint map (with [analog_output_2])' if joint else 'one-muscle map'}"
                             f" for --plant {args.plant}; got {spec!r}")
    if joint:
        return ModbusJointRig(regmap, safe_state=args.safe_state, p0_bar=args.p0)
    return ModbusRig(regmap)


def _joint_controller(args, cc):
    """The controller of ``mckibben run --plant joint``: the integral law (``--ki`` bar/(rad s)) or a registry law."""
    from .control.registry import make_controller
    from .models.mckibben import BAR

    if args.controller == "policy" or args.policy is not None:
        from .errors import ParameterError

        raise ParameterError("`--controller policy` runs one muscle (MuscleLift-v0's observation); got --plant joint")
    if args.gains_file is not None:
        return args.gains_file.controller(args.period)
    if args.controller == "integral" and args.gains is None:
        ki = 3.0 if args.ki is None else args.ki
        from ._validate import validate_positive

        validate_positive("ki", ki, "bar/(rad s)")
        # A joint gain k_I in Pa/(rad s) is a controller gain k_I / (2 span) in 1/(rad s); no added lag.
        return make_controller("integral", k_i=cc.controller_gain(ki * BAR), lag=0.0, period=args.period)
    if args.ki is not None:
        from .errors import ParameterError

        raise ParameterError(f"`--ki` is the integral law's (bar/(rad s)); give --gains k_i=... for {args.controller}")
    return make_controller(args.controller, **_gains(args.gains), period=args.period)


def _run_gains_file(args) -> None:
    """Resolve ``run``'s ``--controller`` and read a ``--gains GAINS.toml`` file into ``args.gains_file``.

    The file names its controller: an explicit ``--controller`` must be the same, ``--ki`` does not apply,
    ``--plant`` must be the file's plant (muscle: one muscle; joint) and ``--period`` its tuned period.
    """
    from .errors import ParameterError

    args.gains_file = None
    text = None if args.gains is None else args.gains.strip()
    if text is None or ("=" in text and not text.lower().endswith(".toml")):  # FIELD=V,... (or none)
        args.controller = args.controller or "integral"
        return
    if not text.lower().endswith(".toml") and not os.path.exists(text):
        raise ParameterError(f"`--gains` must be FIELD=NUMBER,... or a gains file (GAINS.toml); got {text!r}")
    from .experiments.offline_tune import read_gains

    g = read_gains(text)
    if args.controller is not None and args.controller != g.name:
        raise ParameterError(f"`--controller {args.controller}` must be the gains file's controller {g.name!r} "
                             f"(or be left out); got {args.controller}")
    if args.ki is not None:
        raise ParameterError(f"`--ki` does not apply with a gains file ({g.source} sets [gains] k_i)")
    plant = "joint" if args.plant == "joint" else "muscle"
    if g.plant is not None and g.plant != plant:
        raise ParameterError(f"`--gains` {g.source} holds gains for a {g.plant} (positions in "
                             f"{'rad' if g.plant == 'joint' else 'm'}); got --plant {args.plant}")
    if g.period is not None and not math.isclose(args.period, g.period, rel_tol=1e-9):
        raise ParameterError(f"`--period` must be the period the gains were tuned at, {g.period:g} s "
                             f"({g.source} [controller] period_s); got {args.period:g}")
    args.controller, args.gains_file = g.name, g


def _gains(text) -> dict:
    """``--gains FIELD=V,...`` as a dict of floats."""
    from .errors import ParameterError

    params = {}
    for item in (text or "").split(","):
        if not item.strip():
            continue
        name, sep, value = item.partition("=")
        if name.strip() in params:
            raise ParameterError(f"`--gains` gives {name.strip()} twice; give each field once")
        try:
            params[name.strip()] = float(value)
        except ValueError:
            raise ParameterError(f"`--gains` must look like FIELD=NUMBER,...; got {item!r}") from None
        if not sep:
            raise ParameterError(f"`--gains` must look like FIELD=NUMBER,...; got {item!r}")
    return params


def _run_cmd(args) -> int:
    from .analysis.metrics import segment_metrics
    from .control.pressure import PressureController
    from .control.reference import check_horizon, parse_reference
    from .models.presets import load_preset
    from .rig.loop import SafetyLimits, run

    _quiet_pymodbus()
    _run_gains_file(args)
    _rig_values(args, server=False)
    if args.plant == "joint":
        return _run_joint(args)
    rig = _open_run_rig(args)
    preset = load_preset(args.preset)
    ctl = _rig_controller(args, preset, PressureController)
    if args.controller == "policy":
        ctl.check_command_scale(rig.p_max_bar, "the rig's full scale")
    args.reference = args.reference or "step:0.02:0.09"
    ref = parse_reference(args.reference)
    check_horizon(ref, t_end=args.duration, name="duration")  # as simulate does with --t-end
    res = run(rig, ctl, ref, period=args.period, duration=args.duration,
              limits=SafetyLimits(max_rate_bar_per_s=args.max_rate), log_dir=args.log,
              meta=dict(rig=args.rig, reference=args.reference, controller=_controller_json(ctl)["name"],
                        k_i=getattr(ctl, "k_i", None),
                        **({"policy": ctl.policy} if args.controller == "policy" else {})),  # which weights ran
              progress=None if args.quiet else _show_progress)
    return _print_run(args, res, ref, segment_metrics)


def _run_joint(args) -> int:
    """``mckibben run --plant joint``: the command split into (P1, P2) around ``--p0``, the angle in rad."""
    from .analysis.metrics import segment_metrics
    from .control.cocontraction import CoContraction
    from .control.reference import check_horizon, parse_reference
    from .models.mckibben import BAR
    from .rig.loop import SafetyLimits, run

    rig = _open_run_rig(args)
    schedule = None if args.p0_schedule is None else _p0_schedule(args.p0_schedule)
    cc = CoContraction(p0=args.p0 * BAR, p_max=rig.p_max_bar * BAR, schedule=schedule)
    ctl = _joint_controller(args, cc)
    args.reference = args.reference or "step:0:0.5:1"
    ref = parse_reference(args.reference)
    check_horizon(ref, t_end=args.duration, name="duration")
    res = run(rig, ctl, ref, period=args.period, duration=args.duration,
              limits=SafetyLimits(max_rate_bar_per_s=args.max_rate), log_dir=args.log,
              meta=dict(plant="joint", rig=args.rig or args.port, reference=args.reference,
                        controller=_controller_json(ctl)["name"], k_i=getattr(ctl, "k_i", None),
                        ki_bar_per_rad_s=args.ki, p0_bar=args.p0, safe_state=args.safe_state),
              progress=None if args.quiet else _show_joint_progress, cocontraction=cc, observe_s=args.observe)
    extra = {"plant": "joint", "p0_bar": args.p0, "safe_state": res.safe_state,
             **({"p0_schedule_bar": [[t, p / BAR] for t, p in cc.schedule]} if cc.schedule else {}),
             "final_p1_bar": float(res.p1_cmd[-1]) if res.t.size else None,
             "final_p2_bar": float(res.p2_cmd[-1]) if res.t.size else None,
             "safe_state_final_angle_rad": float(res.after["x"][-1]) if res.after["x"].size else None}
    return _print_run(args, res, ref, segment_metrics, extra)


def _print_run(args, res, ref, segment_metrics, extra=None) -> int:
    """Print the run's metrics (JSON or a table); 3 if a fault stopped it."""
    if not args.quiet:
        print(file=sys.stderr)
    # The same segment rules as `simulate`: every reference change starts a segment; the top-level
    # step numbers are those of the last step, from its own change.
    segs = segment_metrics(res, reference=ref) if res.x.size > 1 else None
    out = _run_metrics(res, segs)
    if (extra or {}).get("plant") == "joint":
        out = _rad_keys(out)  # the same names as `simulate --plant joint`: the position is an angle
    out.update(extra or {})
    if args.json:
        print(json.dumps(_finite(out), allow_nan=False))
    else:
        for k, v in out.items():
            print(f"{k:24s} {v}")
    return 3 if res.faulted else 0


def _show_progress(d) -> None:
    """The live line of ``mckibben run`` on stderr: time (s), position (cm), error (mm), pressure (bar)."""
    print(f"\rt {d['t']:6.2f} s  x {d['x'] * 100:6.2f} cm  error {d['error'] * 1e3:+7.2f} mm  "
          f"p {d['p']:4.2f} bar  overruns {d['overruns']}", end="", file=sys.stderr, flush=True)


def _show_joint_progress(d) -> None:
    """The live line of ``mckibben run --plant joint``: time (s), angle and error (rad), both pressures (bar)."""
    print(f"\rt {d['t']:6.2f} s  theta {d['x']:+6.3f} rad  error {d['error']:+6.3f} rad  "
          f"p1 {d['p1']:4.2f} p2 {d['p2']:4.2f} bar  overruns {d['overruns']}", end="", file=sys.stderr, flush=True)


def _run_metrics(res, segs) -> dict:
    """The metrics object of ``mckibben run``, the keys of ``simulate`` (m, s, %) plus the rig's stop and timing."""
    import numpy as np

    met = segs.last_step if segs else None
    return {
        "final_x_m": float(res.x[-1]) if res.x.size else None,
        "max_x_m": float(np.max(res.x)) if res.x.size else None,
        "overshoot_pct": met.overshoot_pct if met else None,
        "t95_s": met.t95_s if met else None,
        "steady_state_error_m": met.steady_state_error_m if met else None,
        "tracking_error_min_m": float(np.min(res.x_ref - res.x)) if res.x.size else None,
        "tracking_error_max_m": float(np.max(res.x_ref - res.x)) if res.x.size else None,
        "saturated": res.saturated,
        "limit_contact": False,
        "settled": met.settled if met else None,
        "stick_slip_transitions": None,
        "diverged": False,
        "stop_reason": res.stop_reason,
        "fault_detail": res.fault_detail,
        "vented": res.vented,
        "overruns": res.overruns,
        "cycles": int(res.t.size),
        "timing": res.timing(),
        "log": str(res.log_path) if res.log_path else None,
        "step_segment": met.index if met else None,
        "segments": segs.as_dicts() if segs else [],
        "segment_summary": segs.summary.as_dict() if segs else None,
    }


def _log_cmd(args) -> int:
    from .rig.log import convert_log, read_log

    lg = read_log(args.run)
    if args.log_cmd == "show":
        out = {
            "path": str(lg.path),
            "samples": int(lg.columns["t_s"].size),
            "duration_s": lg.duration_s,
            "complete": lg.complete,
            "end": lg.end,
            "faults": [f"{t:.3f} s: {msg}" for t, msg in lg.faults],
            "torn_lines": lg.torn_lines,
            "meta": lg.meta,
        }
        if args.json:
            print(json.dumps(_finite(out), allow_nan=False, default=str))
        else:
            for k, v in out.items():
                print(f"{k:12s} {v}")
    elif args.log_cmd == "convert":
        print(f"wrote {convert_log(lg, args.out)}")
    else:
        from .report.figures import plot_run_log

        print(f"wrote {plot_run_log(lg, args.out)}")
    return 0


def _reproduce(args) -> int:
    from .report.reproduce import reproduce

    t0 = time.perf_counter()
    report = reproduce(args.out, progress=not args.no_progress, compare=args.compare, calibration=args.calibration)
    print(f"wrote {report} and {report.with_suffix('.html')} ({time.perf_counter() - t0:.1f} s)")
    return 0


def _names(text: str | None) -> tuple[str, ...] | None:
    """A comma-separated list of names (None: not given); the study validates them."""
    if text is None:
        return None
    return tuple(n.strip() for n in text.split(",") if n.strip())


def _compare_progress(enabled: bool):
    """A tqdm bar on stderr and the ``progress(done, total, label)`` callable that moves it (None: no bar)."""
    if not enabled:
        return None, None
    from tqdm import tqdm

    bar = tqdm(total=0, desc="compare", unit="sim")

    def progress(done: int, total: int, label: str) -> None:
        bar.total, bar.n = total, done
        bar.set_postfix_str(label, refresh=False)
        bar.refresh()

    return bar, progress


def _compare(args) -> int:
    """``mckibben compare``: :func:`~mckibben.experiments.compare.run_study`, then the files of
    :func:`~mckibben.report.compare.write_compare`; the verdict on stdout (or one JSON object)."""
    from .experiments.compare import run_study
    from .report.compare import verdict, write_compare

    opts = {k: v for k, v in (("budget", args.budget), ("seed", args.seed), ("policy", args.policy)) if v is not None}
    names = {k: _names(getattr(args, k)) for k in ("plants", "contenders", "tasks", "conditions")}
    bar, progress = _compare_progress(not args.no_progress)
    try:
        study = run_study(**names, **opts, quick=args.quick, progress=progress)
    finally:
        if bar is not None:
            bar.close()
    md = write_compare(study, args.out)
    sims, elapsed = study.meta.get("simulations"), study.meta.get("elapsed_s")
    sims, elapsed = (None if sims is None else int(sims)), (None if elapsed is None else float(elapsed))
    lines = verdict(study)
    if args.json:
        out = {"out": str(md.parent), "simulations": sims, "elapsed_s": elapsed, "verdict": lines}
        print(json.dumps(_finite(out), allow_nan=False))
    else:
        print("\n".join(lines))
        took = "" if elapsed is None else f", {elapsed:.1f} s"
        print(f"wrote {md} and its tables and figures ({sims} simulations{took})")
    return 0


class _LazyBar:
    """A tqdm bar on stderr, opened at the first ``progress(done, cost)`` call (an argument refused before the
    work starts leaves stderr with its one line)."""

    def __init__(self, desc: str, unit: str, *, enabled: bool) -> None:
        self.desc, self.unit, self.enabled, self.bar = desc, unit, enabled, None

    def progress(self, done: int, cost: float) -> None:
        if not self.enabled:
            return
        if self.bar is None:
            from tqdm import tqdm

            self.bar = tqdm(desc=self.desc, unit=self.unit)
        self.bar.n = done
        self.bar.set_postfix_str(f"cost {cost:.4g}", refresh=False)
        self.bar.refresh()

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


def _calibration_logs(paths, kind: str | None):
    """The logs named on the command line (``.mlog``: a run log of ``mckibben run``; else a CSV), checked."""
    from .analysis.calibration import log_from_columns, read_csv_log
    from .errors import DataError
    from .rig.log import read_log

    from pathlib import Path

    logs = []
    for p in paths:
        if str(p).endswith(".mlog"):
            run = read_log(p)
            logs.append(log_from_columns(run.columns, name=Path(p).name, faults=run.faults))
        else:
            logs.append(read_csv_log(p))
    kinds = {lg.kind for lg in logs}
    if len(kinds) > 1 or (kind is not None and kinds and kinds != {kind}):
        raise DataError(f"`LOG` files must all record a {kind or 'single kind of plant'}; got "
                        + ", ".join(f"{lg.name}: {lg.kind}" for lg in logs))
    return logs


def _start_spec(args, kind: str):
    from .analysis.calibration import ModelSpec
    from .errors import ParameterError

    if args.file is not None:
        spec = ModelSpec.from_file(args.file)
        if spec.kind != kind:
            raise ParameterError(f"`--file` {args.file} is a {spec.kind} model; the logs record a {kind}")
    else:
        spec = ModelSpec.from_preset(args.preset or ("laas-elbow" if kind == "joint" else "rayon"), kind)
    if args.load_kg is not None:
        if kind != "muscle":
            raise ParameterError("`--load-kg` applies to a muscle's logs (a joint's load is its file's load_mass_kg)")
        from ._validate import validate_interval

        spec = spec.with_values({"load": validate_interval("--load-kg", args.load_kg, 0.0, 500.0, unit="kg")})
    return spec


def _figure_path(figure, inputs, name: str = "--figure"):
    """The PNG path of ``--figure``, checked before any work: it must end in .png, and neither it nor the CSV of
    its data (same stem) may be one of ``inputs`` (paths the command reads or writes)."""
    from pathlib import Path

    from ._io import output_file
    from .errors import ParameterError

    if Path(figure).suffix.lower() != ".png":
        raise ParameterError(f"`{name}` must end in .png (the figure is a PNG, its data a CSV of the same stem); "
                             f"got {str(figure)!r}")
    fig = output_file(figure, name=name)
    for other in inputs:
        clash = next((f for f in (fig, fig.with_suffix(".csv")) if Path(other).resolve() == f.resolve()), None)
        if clash is not None:
            raise ParameterError(f"`{name}` {str(figure)!r} would overwrite {str(other)!r} (its files are "
                                 f"{fig.name} and {fig.with_suffix('.csv').name}): give another name")
    return fig


def _writable_out(out):
    """``--out`` as a Path to a file that can be written (its folders created), else OutputError naming it."""
    from ._io import output_file
    from .errors import OutputError

    out = output_file(out, name="--out")
    if not os.access(out.parent, os.W_OK):
        raise OutputError(f"`--out` cannot be written: no permission in folder {str(out.parent)!r}")
    return out


def _calibration_outputs(out, figure, logs):
    """``(out, figure)`` paths of ``calibrate``, checked before the fit: --out a writable file path that no log
    and neither of the figure's files (its PNG and CSV) is; --figure (default: --out's stem, .png) as
    :func:`_figure_path`."""
    from pathlib import Path

    from .errors import ParameterError

    out = _writable_out(out)
    if any(Path(lg).resolve() == out.resolve() for lg in logs):
        raise ParameterError(f"`--out` {str(out)!r} is one of the logs: give the model file another name")
    if figure is None and out.suffix.lower() in (".png", ".csv"):
        raise ParameterError(f"`--out` {str(out)!r} would be overwritten by the figure's files beside it "
                             f"({out.with_suffix('.png').name}, {out.with_suffix('.csv').name}): name it .toml")
    return out, _figure_path(figure if figure else out.with_suffix(".png"), [*logs, out])


def _calibrate(args) -> int:
    """``mckibben calibrate``: :func:`~mckibben.analysis.calibration.calibrate`, the fitted file and its figure."""
    from .analysis.calibration import calibrate, validate
    from .errors import ParameterError
    from .report.calibration import figure_validation

    if args.targets is not None:
        return _calibrate_targets(args)
    if not args.logs:
        raise ParameterError("`LOG` is required: name the logs to fit (or give --targets paper)")
    out, fig = _calibration_outputs(args.out, args.figure, args.logs)
    logs = _calibration_logs(args.logs, args.plant)
    kind = logs[0].kind
    spec = _start_spec(args, kind)
    bar = _LazyBar("calibrate", "sim", enabled=not args.no_progress)
    try:
        cal = calibrate(logs, spec, free=args.free, starts=args.starts, seed=args.seed,
                        max_evaluations=args.max_evaluations, use_pressures=not args.no_pressures,
                        progress=bar.progress)
    finally:
        bar.close()
    out.write_text(cal.spec.text, encoding="utf-8")
    figure_validation(validate(cal.spec, logs), fig, title=f"calibration on {len(logs)} log(s)")
    summary = dict(cal.summary(), out=str(out), figure=str(fig))
    if args.json:
        print(json.dumps(_finite(summary), allow_nan=False))
    else:
        _print_calibration(cal, out, fig)
    for note in cal.notes:
        print(f"mckibben: warning: {note}", file=sys.stderr)
    return 0


def _print_calibration(cal, out, fig) -> None:
    print(f"{'parameter':22s} {'start':>12s} {'fitted':>12s} {'95 % interval':>27s}  unit")
    for n in cal.free:
        a, b = cal.intervals[n]
        unit = cal.spec.parameter(n).unit
        print(f"{n:22s} {cal.start_values[n]:12.5g} {cal.values[n]:12.5g} {a:13.5g} to {b:<11.5g}  {unit}"
              + ("" if cal.pinned[n] else "  (not pinned)"))
    unit = "rad" if cal.spec.kind == "joint" else "m"
    for name, r in cal.rms.items():
        print(f"rms {name}: {r:.4g} {unit}")
    print(f"wrote {out} and {fig} ({cal.simulations} simulations in {cal.batch_calls} batch calls, {cal.time_s:.1f} s)")


def _calibrate_targets(args) -> int:
    """``mckibben calibrate --targets paper``: the twin fitted to the paper's reported figures
    (:func:`~mckibben.experiments.paper_targets.fit_targets`); the file, the targets' table, what changed."""
    from pathlib import Path

    from .experiments.paper_targets import fit_targets

    preset, spec = _targets_start(args)
    bar, progress = _compare_progress(not args.no_progress)
    try:
        fit = fit_targets(preset, free=args.free, spec=spec, starts=args.starts, seed=args.seed,
                          max_evaluations=args.max_evaluations,
                          progress=None if progress is None else (lambda n, c: progress(n, n, f"cost {c:.4g}")))
    finally:
        if bar is not None:
            bar.close()
    out = Path(args.out)
    out.write_text(fit.spec.text, encoding="utf-8")
    if args.json:
        print(json.dumps(_finite(dict(fit.summary(), out=str(out))), allow_nan=False))
    else:
        _print_targets(fit, out)
    for note in fit.notes:
        print(f"mckibben: warning: {note}", file=sys.stderr)
    return 0


def _targets_start(args):
    """``(prototype, start model)`` of ``calibrate --targets paper``; what only a log fit takes is refused."""
    from ._validate import validate_choice
    from .analysis.calibration import ModelSpec
    from .errors import ParameterError

    given = [flag for flag, on in (("LOG", bool(args.logs)), ("--load-kg", args.load_kg is not None),
                                   ("--no-pressures", args.no_pressures), ("--figure", args.figure is not None))
             if on]
    if given:
        raise ParameterError(f"`{given[0]}` cannot be given with `--targets paper`: the paper's figures are the data "
                             "(the loads are the paper's; no figure is drawn)")
    if args.plant == "joint" or args.preset in _JOINT_PRESETS:
        raise ParameterError(f"`--targets paper` fits a muscle (rayon, plastic, metal): the paper reports no figures "
                             f"for a joint; got {'--plant joint' if args.plant == 'joint' else '--preset ' + args.preset}")
    if args.file is None:
        return validate_choice("--preset", args.preset or "rayon", _MUSCLE_PRESETS), None
    spec = ModelSpec.from_file(args.file)
    name = spec.preset().name if spec.kind == "muscle" else None
    if name not in _MUSCLE_PRESETS:
        raise ParameterError(f"`--file` {args.file} must be a model of one of the paper's muscles "
                             f"({', '.join(_MUSCLE_PRESETS)}: its [muscle] name); got {name or 'a joint'!r}")
    return name, spec


def _target_text(value: float, unit: str) -> str:
    if not math.isfinite(value):
        return "not measured"
    return f"{value * 100:.4g} cm" if unit == "m" else f"{value:.4g} {unit}".rstrip()


def _print_targets(fit, out) -> None:
    win0, win = fit.within(False), fit.within()
    start = "preset model" if fit.start.source.startswith("preset:") else "start model"
    print(f"{'target':22s} {'paper':>18s} {start:>14s} {'fitted':>14s}  within")
    for t in fit.targets:
        scale, unit = (100.0, "cm") if t.unit == "m" else (1.0, t.unit)
        paper = f"{t.value * scale:.4g} +- {t.tolerance * scale:.3g} {unit}".rstrip()
        print(f"{t.name:22s} {paper:>18s} {_target_text(fit.start_model[t.name], t.unit):>14s} "
              f"{_target_text(fit.fitted_model[t.name], t.unit):>14s}  {'yes' if win[t.name] else 'no'}"
              + ("" if win0[t.name] == win[t.name] else f" (start: {'yes' if win0[t.name] else 'no'})"))
    from .experiments.paper_targets import CHANGED_FACTOR

    print("changed assumptions, the most moved first:" if fit.changed
          else f"no assumption moved beyond {(CHANGED_FACTOR - 1.0) * 100:g} %")
    for c in fit.changed:
        print(f"  {c['name']:22s} {c['start']:.4g} -> {c['fitted']:.4g} {c['unit']} (x{c['factor']:.3g}): {c['doc']}"
              + ("" if fit.pinned[c['name']] else " (not pinned)"))
    print(fit.sentence())
    print(f"wrote {out} ({fit.simulations} simulations in {fit.batch_calls} batch calls, {fit.time_s:.1f} s)")


def _validate_cmd(args) -> int:
    """``mckibben validate``: each log simulated from its commands; errors per log and pooled, and the baseline's."""
    from .analysis.calibration import ModelSpec, validate

    spec = ModelSpec.from_file(args.model)
    fig = _figure_path(args.figure, [args.model, *args.logs]) if args.figure else None
    logs = _calibration_logs(args.logs, spec.kind)
    res = validate(spec, logs)
    for note in res.notes:
        print(f"mckibben: note: {note}", file=sys.stderr)
    if fig is not None:
        from .report.calibration import figure_validation

        figure_validation(res, fig, title=f"validation on {len(logs)} held-out log(s)")
    if args.json:
        print(json.dumps(_finite(res.to_dict()), allow_nan=False))
        return 0
    key = f"rms_{res.unit}"
    print(f"{'log':36s} {'rms':>10s} {'max |e|':>10s} {'baseline rms':>13s} {'baseline max':>13s}  ({res.unit})")
    for row in [*res.logs, dict(res.pooled, log="pooled")]:
        b = row.get("baseline", {})
        print(f"{row['log']:36s} {row[key]:10.4g} {row['max_abs']:10.4g} {b.get(key, float('nan')):13.4g} "
              f"{b.get('max_abs', float('nan')):13.4g}")
    return 0


def _tune(args) -> int:
    """``mckibben tune``: :func:`~mckibben.experiments.offline_tune.tune_offline`, printed (a table or one JSON
    object), the gains file with ``--out``; 1 if no candidate was admissible within the budget."""
    from .experiments.offline_tune import DEFAULT_BUDGET, load_spec, tune_offline, write_gains
    from .experiments.compare import MARGIN

    t0 = time.perf_counter()
    if args.out is not None:  # before the search: a path that cannot be written would waste it
        _writable_out(args.out)
    spec = load_spec(preset=args.preset, file=args.file)
    t = tune_offline(spec, controller=args.controller, objective=args.objective, max_overshoot=args.max_overshoot,
                     load_kg=args.load_kg, reference=args.reference, t_end=args.t_end,
                     budget=DEFAULT_BUDGET if args.budget is None else args.budget, seed=args.seed,
                     margin=MARGIN if args.margin is None else args.margin)
    if args.out is not None and t.gains is not None:
        write_gains(t, args.out, name="--out")
    out = {**t.as_dict(), "elapsed_s": time.perf_counter() - t0, "out": args.out if t.gains is not None else None}
    if args.json:
        print(json.dumps(_finite(out), allow_nan=False))
    else:
        _print_tuning(t, out)
    if t.gains is None:
        print(f"mckibben: {t.note}: loosen --max-overshoot, raise --budget or change --reference", file=sys.stderr)
        return 1
    return 0


def _print_tuning(t, out: dict) -> None:
    """The table of ``mckibben tune``: the gains with their units, the objective, the bound, the segments."""
    from .experiments.offline_tune import unit_of

    u = t.unit
    print(f"{'controller':14s} {t.controller} on {t.source}" + ("" if t.load_kg is None else f", {t.load_kg:g} kg"))
    if t.calibration:
        print(f"{'calibration':14s} {t.calibration}")
    for name, value in (t.gains or {}).items():
        print(f"{name:14s} {value:.6g} {unit_of(name, u)}")
    fixed = ", ".join(f"{k} {v}" for k, v in t.fixed.items())
    print(f"{'fixed':14s} {fixed}")
    print(f"{'objective':14s} {t.objective} = {t.objective_value:.4g} s, overshoot <= {100 * t.max_overshoot:g} %")
    if t.bound is not None:
        b = t.bound
        print(f"{'linear bound':14s} k_i <= {b['value']:.4g} {b['unit']} (tuned: {b['ratio']:.3g} of it)")
    print(f"{'bound, margin':14s} {t.bound_note}")
    print(f"{'simulations':14s} {t.simulations} ({t.admissible} of {t.candidates} candidates admissible, "
          f"{out['elapsed_s']:.1f} s)")
    print(f"{'segment':8s} {'from':>9s} {'to':>9s} {'overshoot %':>12s} {'t95 s':>8s} {'error ' + u:>11s} "
          f"{'IAE ' + u + ' s':>11s}")
    for s in t.segments:
        t95 = "never" if s["t95_s"] is None else f"{s['t95_s']:.3f}"
        print(f"{s['segment']:<8d} {s['x_from']:9.4g} {s['x_to']:9.4g} {s['overshoot_pct']:12.3g} {t95:>8s} "
              f"{s['steady_error']:11.3g} {s['iae']:11.4g}")
    if out["out"]:
        print(f"wrote {out['out']}")


def main(argv: list[str] | None = None) -> int:
    """Entry point; returns the exit status.

    0 on success (and for ``--help``/``--version``), 1 when ``tune`` finds no admissible gains, 2 for
    invalid input (one line on stderr), 3 for a rig run stopped by a fault, 130 when interrupted (Ctrl-C),
    141 when the reader of stdout went away (``| head``): the output is dropped quietly, as Unix tools do.
    """
    try:
        status = _main(argv)
        sys.stdout.flush()  # here, not at interpreter exit, where a closed pipe could only be reported
        return status
    except BrokenPipeError:
        _drop_stdout()
        return 128 + 13  # SIGPIPE


def _drop_stdout() -> None:
    """Point stdout at /dev/null so that the interpreter's final flush cannot fail again."""
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
    except (OSError, ValueError):  # stdout without a file descriptor (captured in process)
        pass


def _main(argv: list[str] | None) -> int:
    parser = build_parser(sys.argv[1:] if argv is None else argv)
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # --help, --version, or a usage error already printed on one line
        return exc.code if isinstance(exc.code, int) else 0
    try:
        return _dispatch(args)
    except KeyboardInterrupt as exc:
        print(f"mckibben: {str(exc) or 'interrupted'}", file=sys.stderr)
        return 130
    except BrokenPipeError:
        raise
    except OSError as exc:  # an output path the library did not check first
        where = f"{exc.filename}: " if exc.filename else ""
        print(f"mckibben: error: {where}{exc.strerror or exc}", file=sys.stderr)
        return 2


def _dispatch(args) -> int:
    try:
        if args.command == "simulate":
            return _simulate(args)
        if args.command == "stability":
            return _stability(args)
        if args.command == "muscle":
            return _muscle(args)
        if args.command == "joint":
            return _joint_cmd(args)
        if args.command == "sweep":
            return _sweep(args)
        if args.command == "identify":
            return _identify(args)
        if args.command == "calibrate":
            return _calibrate(args)
        if args.command == "validate":
            return _validate_cmd(args)
        if args.command == "rig":
            return _rig_cmd(args)
        if args.command == "run":
            return _run_cmd(args)
        if args.command == "log":
            return _log_cmd(args)
        if args.command == "compare":
            return _compare(args)
        if args.command == "tune":
            return _tune(args)
        return _reproduce(args)
    except MckibbenError as exc:
        print(f"mckibben: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
