"""Pictures of a transition from its JSON report (the ``plot`` extra: matplotlib).

One figure, three panels, as in the paper: a top view of the stepping foot's
and the COM's paths, desired and achieved, with the footprints (Figure 5);
the stepping foot's speed against its bell (Figure 1); the COM's speed
against its three-phase profile with t0..t3 marked (Figure 2). A multi-step
report (``stepcli steps``, or a transition planned as several steps) draws
every step: each step's paths and footprints in the top view, and the speeds
one after the other over the whole sequence, each step's start marked.

Everything is drawn in metres and seconds (file units times the report's
``metres_per_unit``), so clips from different sources compare. Desired speeds
are the report's planned ones; achieved speeds are central differences of the
achieved positions. The PNG is drawn off-screen with fixed metadata, so the
same report gives the same bytes on one matplotlib version.
"""

import io as bytes_io
import os

import numpy as np

from . import report
from .errors import StepcliError
from .io.atomic import atomic_write_bytes

INSTALL_HINT = "plotting needs matplotlib: pip install 'stepcli[plot]'"
FOOTPRINT_RADIUS_M = 0.04  # drawn size of a footprint marker (the report has no foot heading)
# Achieved drawn wide and pale under a thin dashed desired line, so both show where they coincide.
DESIRED = {"linestyle": "--", "linewidth": 1.2, "zorder": 3}
ACHIEVED = {"linestyle": "-", "linewidth": 3.5, "alpha": 0.4, "zorder": 2}
FOOT_COLOUR, COM_COLOUR, SUPPORT_COLOUR = "tab:red", "tab:blue", "tab:green"


def require() -> None:
    """Raise the install hint now if matplotlib is missing (before any other work is done)."""
    figure_class()


def figure_class():
    """matplotlib's (Figure, FigureCanvasAgg), or the install hint as a StepcliError."""
    try:
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure
    except ImportError:
        raise StepcliError(INSTALL_HINT, 1) from None
    return Figure, FigureCanvasAgg


def series(rep: dict) -> dict:
    """The report's arrays in metres and seconds, floor points as (F, 2).

    Keys: time (F,); desired_foot/achieved_foot/support (F, 2) floor points;
    desired_com/achieved_com (F, 2); foot_speed/com_speed (F,) planned m/s or
    None; achieved_foot_speed, achieved_com_speed (F,) m/s.
    """
    scale = rep["units"]["metres_per_unit"]
    ground = [a for a in range(3) if a != "xyz".index(rep["units"]["up_axis"])]
    frames, chosen = rep["per_frame"], rep["chosen"]
    time = np.asarray(frames["time"], float)
    world = lambda key: None if frames.get(key) is None else np.asarray(frames[key], float) * scale
    floor = lambda points: None if points is None else points[:, ground]
    foot, com = world("achieved_foot"), world("achieved_com")
    # The planned foot speed is the rate along the start -> target chord (the
    # lift rides on top of it), so the achieved one is measured along it too.
    chord = (np.asarray(chosen["target"], float) - np.asarray(chosen["start_foot"], float)) * scale
    length = np.linalg.norm(chord)
    velocity = _derivative(foot, time)
    along = velocity @ (chord / length) if length > 0 else np.linalg.norm(velocity, axis=1)
    planned = lambda key: None if frames.get(key) is None else np.asarray(frames[key], float) * scale
    return {
        "time": time,
        "desired_foot": floor(world("desired_foot")), "achieved_foot": floor(foot),
        "support": floor(world("support_foot")),
        "desired_com": world("desired_com"), "achieved_com": com,
        "foot_speed": planned("foot_speed"), "com_speed": planned("com_speed"),
        "achieved_foot_speed": along,
        "achieved_com_speed": np.linalg.norm(_derivative(com, time), axis=1),
        "ground_axes": "".join("xyz"[a] for a in ground),
    }


def _derivative(points: np.ndarray, time: np.ndarray) -> np.ndarray:
    """d points / dt by central differences (one-sided at the ends)."""
    if len(time) < 2:
        return np.zeros_like(points)
    return np.gradient(points, time, axis=0)


def figure(rep: dict):
    """The three-panel matplotlib Figure of a report, one step or several (no pyplot, no window)."""
    Figure, FigureCanvasAgg = figure_class()
    steps = report.steps_of(rep)
    starts = np.concatenate([[0.0], np.cumsum([s["chosen"]["duration"] for s in steps])[:-1]])
    drawn = [(step, _shifted(series(step), start)) for step, start in zip(steps, starts)]
    fig = Figure(figsize=(12, 5.6), dpi=100, layout="constrained")
    FigureCanvasAgg(fig)
    grid = fig.add_gridspec(2, 2, width_ratios=(1.05, 1))
    _top_view(fig.add_subplot(grid[:, 0]), drawn)
    _foot_speed(fig.add_subplot(grid[0, 1]), drawn)
    _com_speed(fig.add_subplot(grid[1, 1]), drawn)
    fig.suptitle(_title(rep) if len(steps) == 1 else _steps_title(rep, steps), fontsize=11)
    return fig


def _shifted(data: dict, start: float) -> dict:
    """``data`` with its times starting at ``start`` seconds (a later step of a sequence)."""
    return dict(data, time=data["time"] + start, start=start)


def _title(rep: dict) -> str:
    chosen, inputs = rep["chosen"], rep.get("inputs", {})
    names = " -> ".join(os.path.basename(str(inputs.get(k, "?"))) for k in ("a", "b"))
    scale = rep["units"]["metres_per_unit"]
    step = chosen.get("foot_model", {}).get("distance")
    what = f"{chosen['stepping_foot']} foot steps" + (f" {step * scale:.2f} m" if step is not None else "")
    example = _from_example(rep)
    return (f"{names}: {what} in {chosen['duration']:.2f} s ({chosen['method']}, {chosen['model']} model"
            + (f")\nfoot and COM profiles from the step example {example}" if example else ")"))


def _steps_title(rep: dict, steps: list) -> str:
    inputs, chosen = rep.get("inputs", {}), rep["chosen"]
    end = inputs.get("end")
    names = os.path.basename(str(inputs.get("a", "?"))) + (f" -> {os.path.basename(str(end))}" if end else "")
    sides = "".join(s["chosen"]["stepping_foot"][0].upper() for s in steps)
    return (f"{names}: {len(steps)} steps ({sides}) in {chosen['duration']:.2f} s "
            f"({chosen['method']}, {chosen['model']} model)")


def _top_view(ax, drawn) -> None:
    """Figure 5: paths on the floor and the footprints, seen from above (every step of a sequence)."""
    from matplotlib.patches import Circle

    several = len(drawn) > 1
    for k, (rep, data) in enumerate(drawn):
        chosen, scale = rep["chosen"], rep["units"]["metres_per_unit"]
        ground = [("xyz").index(a) for a in data["ground_axes"]]
        point = lambda key: np.asarray(chosen[key], float)[ground] * scale  # noqa: E731
        named = lambda label: label if k == 0 else None  # noqa: E731 -- one legend entry per kind
        for key, colour, label in (("foot", FOOT_COLOUR, "stepping foot"), ("com", COM_COLOUR, "COM")):
            desired, achieved = data[f"desired_{key}"], data[f"achieved_{key}"]
            if desired is not None:
                ax.plot(*desired.T, color=colour, label=named(f"{label} desired"), **DESIRED)
            ax.plot(*achieved.T, color=colour, label=named(f"{label} achieved"), **ACHIEVED)
        ax.plot(*data["support"].T, color=SUPPORT_COLOUR, marker=".", markersize=2, linestyle="none",
                label=named("support foot achieved"))
        prints = (("start_foot", FOOT_COLOUR, "start"), ("target", FOOT_COLOUR, f"{k + 1}" if several else "target"),
                  ("support_position", SUPPORT_COLOUR, "support"))
        for key, colour, label in prints[1:2] if several and k > 0 else prints:
            centre = point(key)
            ax.add_patch(Circle(centre, FOOTPRINT_RADIUS_M, facecolor=colour, alpha=0.18, edgecolor=colour))
            ax.annotate(label, centre, xytext=(0, 9), textcoords="offset points",
                        ha="center", fontsize=8, color=colour)
        com_model = chosen.get("com_model") or {}
        if com_model.get("model") == "bezier" and data["desired_com"] is not None:
            control = np.asarray(com_model["control_point"], float) * scale
            polygon = np.array([data["desired_com"][0], control, data["desired_com"][-1]])
            ax.plot(*polygon.T, color=COM_COLOUR, linestyle=":", linewidth=0.8, marker="x", markersize=4,
                    label=named("COM Bezier control polygon"))
        elif com_model.get("model") == "pendulum":
            cop = np.asarray(com_model["cop"], float) * scale
            ax.plot(*cop.T, color=COM_COLOUR, linestyle=":", linewidth=0.8,
                    label=named("centre of pressure the pendulum needs"))
    axes = drawn[0][1]["ground_axes"]
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel(f"{axes[0]} (m)")
    ax.set_ylabel(f"{axes[1]} (m)")
    ax.set_title("top view", fontsize=10)
    ax.legend(fontsize=7, loc="best")
    ax.grid(True, linewidth=0.3)


def _from_example(rep) -> str | None:
    """The step-database example whose progress profiles the plan follows, if any."""
    example = rep["chosen"].get("example") or {}
    return example.get("name") if example.get("profiles_from_example") else None


def _foot_speed(ax, drawn) -> None:
    """Figure 1: the stepping foot's speed and its bell (or the example's profile it follows), step by step."""
    for k, (rep, data) in enumerate(drawn):
        t = data["time"]
        example = _from_example(rep)
        named = lambda label: label if k == 0 else None  # noqa: E731
        if data["foot_speed"] is not None:
            ax.plot(t, data["foot_speed"], color=FOOT_COLOUR, **DESIRED,
                    label=named("desired (example's profile)" if example else "desired (bell)"))
        ax.plot(t, data["achieved_foot_speed"], color=FOOT_COLOUR, label=named("achieved, along the step"),
                **ACHIEVED)
        window = rep["chosen"].get("foot_model", {}).get("window")
        if window is not None and not example:
            ax.axvspan(*(data["start"] + np.asarray(window, float)), color=FOOT_COLOUR, alpha=0.06,
                       label=named("bell window"))
    ax.set_xlabel("time (s)")
    ax.set_ylabel("foot speed (m/s)")
    ax.set_title("stepping foot speed", fontsize=10)
    ax.legend(fontsize=7, loc="upper right")
    ax.grid(True, linewidth=0.3)


def _com_speed(ax, drawn) -> None:
    """Figure 2: the COM's desired speed (three phases, the pendulum's, or the example's) and the
    achieved one, t0..t3 marked; for several steps, each step's t0..t3 and its number at its start."""
    names = ("t0", "t1", "t2", "t3")
    ticks, labels = [], []
    for k, (rep, data) in enumerate(drawn):
        t = data["time"]
        named = lambda label: label if k == 0 else None  # noqa: E731
        if data["com_speed"] is not None:
            model = (rep["chosen"].get("com_model") or {}).get("model")
            source = "example's profile" if _from_example(rep) else "pendulum" if model == "pendulum" else "three phases"
            ax.plot(t, data["com_speed"], color=COM_COLOUR, **DESIRED, label=named(f"desired ({source})"))
        ax.plot(t, data["achieved_com_speed"], color=COM_COLOUR, label=named("achieved"), **ACHIEVED)
        timings = rep["chosen"]["timings"]
        for name in names:
            ax.axvline(data["start"] + timings[name], color="0.4", linewidth=0.7, linestyle=":")
        ticks += [data["start"] + timings[n] for n in names]
        labels += list(names) if len(drawn) == 1 else [f"{k + 1}", "", "", ""]
    marks = ax.secondary_xaxis("top")
    marks.set_xticks(ticks, labels=labels, fontsize=8)
    # No title above this panel: t0..t3 are marked there, and a title between the two speed
    # panels read as the upper one's axis label (issue 21). The y label says what it is.
    ax.set_xlabel("time (s)")
    ax.set_ylabel("centre of mass speed,\nfloor plane (m/s)")
    ax.legend(fontsize=7, loc="upper left")
    ax.grid(True, linewidth=0.3)


def png_bytes(rep: dict) -> bytes:
    """The figure as PNG bytes, with no software or date metadata."""
    return figure_png(figure(rep))


def figure_png(fig) -> bytes:
    """A matplotlib Figure as PNG bytes, with no software or date metadata (deterministic)."""
    buffer = bytes_io.BytesIO()
    fig.savefig(buffer, format="png", metadata={"Software": None})
    return buffer.getvalue()


def check_output(output) -> None:
    """Before any work: a plot is a ``.png`` (or ``-``) and matplotlib is installed."""
    if not str(output).lower().endswith(".png") and str(output) != "-":
        raise StepcliError(f"{output}: plots are written as .png", 2)
    require()


def plot_report(rep: dict, output) -> None:
    """Write the figure of a report to ``output`` (PNG, atomically; ``-`` is stdout)."""
    check_output(output)
    atomic_write_bytes(output, png_bytes(rep))


def plot_file(report_path, output) -> None:
    """Read a report file and write its figure."""
    rep = report.read(report_path)
    try:
        plot_report(rep, output)
    except (KeyError, TypeError, ValueError, IndexError, AttributeError) as e:  # a report edited or made by hand
        raise StepcliError(f"{report_path}: not a stepcli transition or steps report "
                           f"({type(e).__name__}: {str(e)[:80]})") from None
