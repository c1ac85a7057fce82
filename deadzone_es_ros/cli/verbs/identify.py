"""``deadzone-es identify``: CL-MOESP (Appendix B) from a recorded identification experiment.

Input: a bag recorded with ``deadzone-es run --config … --config config/identify.yaml --record
BAG`` (r¹ from /excitation; y and u from /measurement: its JointState positions are y followed
by the applied input u_a, the last entry), or the ``identification.csv`` an offline
``deadzone-es simulate --out DIR`` writes (or DIR itself). Output: a parameter-file overlay that
makes the identified model the controller's design model (``controller.design_model:
identified`` and ``identified.A/B/C/D``), accepted by ``--config`` and ``--params-file``.
"""

from __future__ import annotations

import json
import os
import sys

from ..errors import CliError, OutputError

HELP = "identify the plant (CL-MOESP, Appendix B) from a recorded bag; write a design-model overlay"


def add_arguments(parser) -> None:
    parser.add_argument("bag", metavar="BAG", help="bag directory / .mcap, or an offline run's identification.csv "
                                                   "(or its --out DIR)")
    parser.add_argument("--order", type=int, default=4, metavar="N", help="model order n (default 4)")
    parser.add_argument("--block-rows", type=int, default=20, metavar="K", help="block rows k (default 20)")
    parser.add_argument("--validate", type=float, default=0.3, metavar="FRACTION",
                        help="last fraction of the data held out for validation (default 0.3; 0 = none)")
    parser.add_argument("--method", choices=("cl-moesp", "po-moesp"), default="cl-moesp",
                        help="cl-moesp (closed loop, r as instrument; default) or po-moesp (open loop)")
    parser.add_argument("--no-feedthrough", action="store_true", help="fix D = 0")
    parser.add_argument("--horizon", type=float, default=2.0, metavar="S",
                        help="validation: simulate windows of this many seconds (x0 fitted per window)")
    parser.add_argument("--config", action="append", default=[], metavar="FILE",
                        help="parameter files of the true plant, for the comparison (default: the bag's run "
                             "metadata)")
    parser.add_argument("--out", required=True, metavar="MODEL.yaml", help="write the overlay here")
    parser.add_argument("--plot", metavar="PNG", help="singular values, validation outputs, Bode magnitude")
    parser.add_argument("--json", metavar="FILE", help="write the results (eigenvalues, VAF, …) as JSON")


# -- reading -----------------------------------------------------------------------------------------

def read_bag(path: str):
    """(r, u, y, sample_time, run parameters or {}, notes) from a bag; ``notes``: ``warning``,
    what the reader worked around, and ``truncation``, where a truncated bag stops (or None)."""
    import numpy as np

    from ...core.errors import ConfigError
    from ...core.parameters import SPECS, check_value
    from ...io.bag import BagError, BagReader

    try:
        reader = BagReader(path)
        r, rows = [], []
        for message in reader.messages(["/excitation", "/measurement"]):
            if message.topic == "/excitation":
                r.append(message.float64())
            else:
                rows.append(list(message.decode().position))
        truncation = reader.truncation
        run = reader.run_metadata()
    except BagError as exc:
        raise CliError(str(exc)) from None
    if not r:
        raise CliError(f"bag '{path}' has no /excitation messages"
                       + (f" ({truncation})" if truncation else "")
                       + ": record an identification experiment (--config config/identify.yaml)")
    if not rows:
        raise CliError(f"bag '{path}' has no /measurement messages" + (f" ({truncation})" if truncation else ""))
    width = len(rows[0])
    if width < 2 or any(len(row) != width for row in rows):
        raise CliError(f"bag '{path}': /measurement positions must be y followed by u_applied, of one length")
    steps = min(len(r), len(rows))
    data = np.asarray(rows[:steps], dtype=float)
    params = (run or {}).get("parameters") or {}
    try:
        sample_time = check_value(SPECS["sample_time"], params.get("sample_time", SPECS["sample_time"].default))
    except ConfigError as exc:
        raise CliError(f"bag '{path}': the run metadata's {exc}") from None
    notes = {"warning": reader.warning,
             "truncation": f"bag '{path}' is {truncation}; identified from the readable {steps} steps"
             if truncation else None}
    return np.asarray(r[:steps]), data[:, -1], data[:, :-1], sample_time, params, notes


def read_csv(path: str):
    """(r, u, y, sample_time, None, no notes) from an offline run's identification.csv; a file that is
    not one (not UTF-8 text, rows of another width, no data, a t column that does not increase)
    is one line (CliError) naming the file and the problem."""
    import math

    import numpy as np

    if os.path.isdir(path):
        path = os.path.join(path, "identification.csv")
    if not os.path.isfile(path):
        raise CliError(f"'{path}' is neither a bag nor an identification.csv")
    try:
        with open(path, encoding="utf-8") as handle:
            lines = handle.read().splitlines()
    except UnicodeDecodeError as exc:
        raise CliError(f"'{path}' is not a UTF-8 text file (byte {exc.start}): not an identification.csv") from None
    except OSError as exc:
        raise CliError(f"cannot read '{path}': {exc.strerror or exc}") from None
    header = [name.strip() for name in lines[0].split(",")] if lines else []
    needed = ("t", "excitation", "u_applied")
    if any(name not in header for name in needed) or not any(h.startswith("y") for h in header):
        raise CliError(f"'{path}': expected columns t,excitation,u_applied,y1..yp, got {','.join(header)}")
    rows = []
    for number, line in enumerate(lines[1:], start=2):
        if not line.strip():
            continue
        fields = line.split(",")
        if len(fields) != len(header):
            raise CliError(f"'{path}' line {number}: {len(fields)} columns where the header has {len(header)}")
        try:
            row = [float(field) for field in fields]
        except ValueError:
            shown = " ".join(line.split())[:80]
            raise CliError(f"'{path}' line {number}: not a row of numbers: {shown!r}") from None
        if not all(math.isfinite(v) for v in row):
            raise CliError(f"'{path}' line {number}: a value is not finite: {' '.join(line.split())[:80]!r}")
        rows.append(row)
    if not rows:
        raise CliError(f"'{path}' has a header but no data rows")
    table = np.asarray(rows, dtype=float)
    col = {name: j for j, name in enumerate(header)}
    ys = [col[h] for h in header if h.startswith("y")]
    t = table[:, col["t"]]
    ts = float(t[1] - t[0]) if len(t) > 1 else 0.01
    if not ts > 0.0:
        raise CliError(f"'{path}': column t does not increase (t = {t[0]:g}, then {t[1]:g}): no sample time")
    notes = {"warning": None, "truncation": None}
    return table[:, col["excitation"]], table[:, col["u_applied"]], table[:, ys], ts, None, notes


def _is_bag(path: str) -> bool:
    if path.endswith(".mcap"):
        return True
    return os.path.isdir(path) and not os.path.isfile(os.path.join(path, "identification.csv"))


# -- output ------------------------------------------------------------------------------------------

def overlay_text(model, source: str, sample_time: float) -> str:
    """The parameter-file overlay: design the controller on the identified model."""
    from ...io.parameter_files import yaml_value

    n = model.A.shape[0]

    def flat(M):
        return [float(v) for v in M.reshape(-1)]

    lines = [
        f"# Identified by 'deadzone-es identify' ({model.method}, order {model.order}, {model.block_rows} block rows,",
        f"# {model.columns} columns) from {source}; Ts = {sample_time:g} s.",
        "# Overlay: load after the experiment's files, e.g.",
        "#   deadzone-es simulate --config config/physical.yaml --config THIS.yaml",
        "#   ros2 run deadzone_es_ros controller --ros-args --params-file config/physical.yaml --params-file THIS.yaml",
        "/**:",
        "  ros__parameters:",
        "    controller:",
        "      design_model: identified",
        "    identified:",
        f"      A: {yaml_value(flat(model.A))}",
        f"      B: {yaml_value(flat(model.B))}",
        f"      C: {yaml_value(flat(model.C))}",
        f"      D: {yaml_value(flat(model.D))}",
        "      theta_state: 0                # identified states have no physical meaning",
        f"      initial_state: {yaml_value([0.0] * n)}",
    ]
    return "\n".join(lines) + "\n"


def _true_model(params, config_files, sample_time):
    """The plant model the data came from, when known (run metadata or --config)."""
    from ...core.config import build_config
    from ...core.loop import plant_model
    from ...io.parameter_files import load_parameter_files

    if config_files:
        params = load_parameter_files(config_files)
    if not params:
        return None
    try:
        config = build_config(params)
        return plant_model(config)
    except Exception:       # noqa: BLE001 — the comparison is optional
        return None


def plot_identification(path, model, y_val, y_sim, sample_time, true_model=None) -> str:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    from ...core.identification import frequency_response
    from ...io.plotting import save_figure

    p = model.C.shape[0]
    fig, axes = plt.subplots(2 + p, 1, figsize=(9, 4 + 2.5 * p), constrained_layout=True)
    s = model.singular_values
    axes[0].semilogy(np.arange(1, len(s) + 1), s, "o-")
    axes[0].axvline(model.order + 0.5, color="r", ls="--", label=f"order n = {model.order}")
    axes[0].set_title(f"singular values of Υ^½ ({model.method}, k = {model.block_rows})")
    axes[0].legend()
    f = np.logspace(-1, np.log10(min(10.0, 0.49 / sample_time)), 200)
    G = frequency_response(model.A, model.B, model.C, model.D, f, sample_time)
    for j in range(p):
        axes[1].semilogx(f, 20 * np.log10(np.abs(G[:, j, 0])), label=f"identified y{j + 1}")
    if true_model is not None:
        Gt = frequency_response(true_model.A, true_model.B.reshape(-1, 1), true_model.C,
                                true_model.D.reshape(-1, 1), f, sample_time)
        for j in range(min(p, Gt.shape[1])):
            axes[1].semilogx(f, 20 * np.log10(np.abs(Gt[:, j, 0])), "k--", lw=1,
                             label="true" if j == 0 else None)
    axes[1].set_xlabel("f [Hz]")
    axes[1].set_ylabel("|G| [dB]")
    axes[1].set_title("Bode magnitude")
    axes[1].legend(fontsize=8)
    shown = min(len(y_val), int(round(10.0 / sample_time)))      # the first 10 s of the held-out part
    y_val, y_sim = y_val[:shown], y_sim[:shown]
    t = np.arange(len(y_val)) * sample_time
    for j in range(p):
        ax = axes[2 + j]
        if len(y_val):
            ax.plot(t, y_val[:, j], "k", lw=1, label="measured")
            ax.plot(t, y_sim[:, j], "r", lw=0.8, label="simulated")
        ax.set_title(f"validation output y{j + 1}")
        ax.legend(fontsize=8)
    axes[-1].set_xlabel("t [s] (from the start of the held-out part)")
    try:
        save_figure(fig, path, dpi=90)
    finally:
        plt.close(fig)
    return path


def _complex_list(values):
    return [[float(v.real), float(v.imag)] for v in values]


def main(args) -> int:
    import numpy as np

    from ...core.identification import (IdentificationError, cl_moesp, match_eigenvalues, po_moesp, vaf,
                                        windowed_simulation)
    from ._common import check_number, check_output, write_json
    from ._plot_output import check_plot_output

    inputs = (args.bag,)                             # every output path (and the plot's format) before the work
    check_output(args.out, "--out", inputs=inputs)
    check_plot_output(args.plot, "--plot", inputs=inputs)
    check_output(args.json, "--json", inputs=inputs)
    check_number(args.order, "--order", 1, integer=True)
    check_number(args.block_rows, "--block-rows", 1, integer=True)
    check_number(args.horizon, "--horizon", 0.0, exclusive=True, maximum=1e7)   # (simulation.t_end's bound)
    if not 0.0 <= args.validate < 1.0:
        raise CliError(f"--validate {args.validate}: must be in [0, 1)")
    if args.config:                                  # the files are read before the bag is
        from ...io.parameter_files import load_parameter_files

        load_parameter_files(args.config)
    if not os.path.exists(args.bag):
        raise CliError(f"'{args.bag}' does not exist")
    if _is_bag(args.bag):
        r, u, y, ts, params, notes = read_bag(args.bag)
    else:
        r, u, y, ts, params, notes = read_csv(args.bag)
    if notes["warning"]:                             # as load_run: what the reader worked around
        print(f"deadzone-es identify: warning: {notes['warning']}", file=sys.stderr)
    active = np.flatnonzero(r != 0.0)
    if active.size == 0:
        raise CliError(f"'{args.bag}': the excitation is zero throughout (excitation.kind: none?) — record with "
                       "--config config/identify.yaml")
    first, last = int(active[0]), int(active[-1]) + 1
    r, u, y = r[first:last], u[first:last], y[first:last]
    split = len(r) - int(round(args.validate * len(r)))
    try:
        if args.method == "cl-moesp":
            model = cl_moesp(r[:split], u[:split], y[:split], args.order, args.block_rows,
                             feedthrough=not args.no_feedthrough)
        else:
            model = po_moesp(u[:split], y[:split], args.order, args.block_rows, feedthrough=not args.no_feedthrough)
    except IdentificationError as exc:
        raise CliError(str(exc)) from None
    horizon = max(1, int(round(args.horizon / ts)))
    y_val = y[split:]
    y_sim = windowed_simulation(model, u[split:], y_val, horizon) if len(y_val) else y_val
    vafs = vaf(y_val, y_sim) if len(y_val) > 1 else np.full(y.shape[1], np.nan)
    eig = model.eigenvalues
    true_model = _true_model(params, args.config, ts)

    shown = model.singular_values[:min(len(model.singular_values), 2 * args.order + 2)]
    print(f"{model.method}: {split} samples for identification ({model.columns} columns, k = {model.block_rows}), "
          f"{len(y_val)} held out")
    print("singular values: " + " ".join(f"{v:.4g}" for v in shown))
    result = {"method": model.method, "order": model.order, "block_rows": model.block_rows,
              "samples_identification": int(split), "samples_validation": int(len(y_val)),
              "singular_values": [float(v) for v in model.singular_values],
              "eigenvalues": _complex_list(eig), "vaf_percent": [float(v) for v in vafs],
              "validation_horizon_s": horizon * ts, "overlay": args.out}
    if true_model is not None and true_model.A.shape[0] == model.order:
        true = np.linalg.eigvals(true_model.A)
        paired, true_sorted = match_eigenvalues(eig, true)
        rel = np.abs(paired - true_sorted) / np.abs(true_sorted)
        print(f"eigenvalues of A (identified vs true, {true_model.name} model):")
        for est, tru, err in zip(paired, true_sorted, rel):
            print(f"  {est.real:+.6f}{est.imag:+.6f}j   {tru.real:+.6f}{tru.imag:+.6f}j   rel. error {100 * err:.3f} %")
        result.update(true_model=true_model.name, true_eigenvalues=_complex_list(true_sorted),
                      eigenvalues_paired=_complex_list(paired), eigenvalue_relative_error=[float(e) for e in rel])
    else:
        print("eigenvalues of A: " + "  ".join(f"{v.real:+.6f}{v.imag:+.6f}j"
                                                for v in sorted(eig, key=lambda v: -abs(v))))
    print("VAF on the held-out part: " + "  ".join(f"y{j + 1} {v:.3f} %" for j, v in enumerate(vafs))
          + f"   ({horizon * ts:g} s windows)")
    sys.stdout.flush()                               # the results first: then the files
    from ...io.atomic_file import replaced_atomically

    try:
        with replaced_atomically(args.out) as tmp, open(tmp, "w", encoding="utf-8") as handle:
            handle.write(overlay_text(model, args.bag, ts))
    except OSError as exc:
        raise OutputError(f"cannot write --out '{args.out}': {exc.strerror or exc}") from None
    print(f"overlay: {args.out}", flush=True)
    if args.plot:
        result["png"] = args.plot
    write_json(args.json, result)                    # the results before the optional figure
    if args.plot:
        try:
            plot_identification(args.plot, model, y_val, y_sim, ts, true_model)
        except OSError as exc:
            raise OutputError(f"cannot write --plot '{args.plot}': {exc.strerror or exc}") from None
        print(f"plot: {args.plot}")
    if notes["truncation"]:                          # as summarize: the readable prefix is used, exit 1
        print(f"deadzone-es identify: warning: {notes['truncation']}", file=sys.stderr)
        return 1
    return 0
