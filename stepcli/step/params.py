"""Model constants: the paper's, and ones fitted to captures, with provenance.

Both calibrations share one structure (section 3's two models); ``paper``
reproduces Wu, Medina & Zordan (2008) exactly where the paper gives a value,
``fitted`` takes every number from ``stepcli/data/fitted_params.json``, written
by ``stepcli fit`` (``make fit``) from the shared captures.
Lengths are in leg lengths (hip-to-ankle), times in seconds, unless named.
"""

import json
from dataclasses import asdict, dataclass, replace
from importlib import resources

import numpy as np

from ..errors import UsageError

GRAVITY_M_S2 = 9.81
TIMING_SPEED_FLOOR = 0.01  # leg lengths/s added to a foot speed before its logarithm (a foot at rest)


@dataclass(frozen=True)
class Model:
    """One calibration of the stepping model.

    foot_centre:  c, centre of the bell over the foot window, normalised time.
    foot_width_early / foot_width_late: w before / after the centre (equal in
                  the paper: a symmetric Gaussian, w = 0.08).
    foot_floor:   speed floor as a fraction of the peak (0 in the paper): the
                  captured speed has not fallen to zero at lift-off/landing.
    foot_window:  "transition" (the bell spans the whole transition, as in the
                  paper) or "swing" (it spans lift-off t1 to landing t2).
    clearance:    (h0, h1): peak ankle lift = (h0 + h1 * step length) leg lengths.
    com_model:    "bezier" (the paper's path and three-phase speed) or "pendulum"
                  (an inverted pendulum over a centre of pressure under the support
                  foot in the air, from A's COM state to B's: com_path.pendulum).
    com_bend:     bezier: where the middle control point sits on the line from the
                  chord midpoint (0) to the support ankle (1); the paper: 1.
    free_fall_gain: bezier: k in m2 = k * g * sin(theta); the paper: 1.
    end_velocities: bezier: start/end the COM at A's and B's COM speeds (else at rest).
    swing_time:   (s0, s1): lift-off to landing = s0 + s1 * step length seconds,
                  used when no example gives the timing.
    push_share:   share of the non-swing time before lift-off, when A and B stand still.
    seams:        leave A and reach B with their own velocities (step/seam.py) in the
                  blend, the foot's speed and the timing; the paper starts and ends at rest.
    seam_decay_s: how quickly a seam velocity dies away into the transition, seconds.
    pivot:        the support foot turns about "ankle" (the paper) or its "contact"
                  point (the ball when the heel rises or sinks about it, else the heel).
    swing_ankle / swing_toe: empty: the paper's clearance bump over the step's progress;
                  else the fitted swing (step/swing.py) of the ankle and of the toe point:
                  its pulse's lead (s before lift-off), peak (fraction of the swing after
                  lift-off) and settle (s after landing), then its amplitude's non-negative
                  coefficients on swing.FEATURES, leg lengths.
    fitted_lengths: (shortest, longest) step, leg lengths, the fitted lines (swing,
                  timing) saw; longer or shorter steps are read as these (no extrapolation).
    fitted_swings: (shortest, longest) swing, seconds, the swing templates saw.
    gait_swing / gait_stances: empty: several steps in a row stop between steps (each
                  from rest to rest); else they flow (step/gait.py): the swing's (s0, s1)
                  lines for a first, a middle and a last step of a sequence, and the
                  seconds of the weight shift before the first lift-off, of each double
                  stance between steps and of the settling after the last landing.
    gait_seam_gains: (along, onto): the COM's velocity at an inner seam of a flowing sequence
                  on the two terms of step.sequence.seam_terms (the COM moving on with the
                  feet, the weight passing onto the foot just landed).
    timing_before / timing_after: coefficients on step.timing.features (1, ln(v +
                  TIMING_SPEED_FLOOR) at this seam and at the other, duration s, step
                  length): the stance before lift-off from the stepping foot's speeds v
                  (leg lengths/s) at A's last frame and B's first, and the stance after
                  landing the same way round; empty: swing_time and push_share split
                  the transition.
    provenance:   where the numbers come from.
    """

    name: str
    foot_centre: float
    foot_width_early: float
    foot_width_late: float
    foot_floor: float
    foot_window: str
    clearance: tuple
    swing_time: tuple
    push_share: float
    provenance: str
    com_model: str = "bezier"
    com_bend: float = 1.0
    free_fall_gain: float = 1.0
    end_velocities: bool = False
    seams: bool = False
    seam_decay_s: float = 0.0
    pivot: str = "ankle"
    timing_before: tuple = ()
    timing_after: tuple = ()
    swing_ankle: tuple = ()
    swing_toe: tuple = ()
    fitted_lengths: tuple = ()
    fitted_swings: tuple = ()
    gait_swing: tuple = ()
    gait_stances: tuple = ()
    gait_seam_gains: tuple = (1.0, 0.0)

    def with_foot_width(self, width: float | None) -> "Model":
        """The same model with both bell widths set to ``width`` (``--foot-width``)."""
        if width is None:
            return self
        if not 0.0 < width <= 1.0:
            raise UsageError(f"--foot-width must be in (0, 1], not {width}")
        return replace(self, foot_width_early=width, foot_width_late=width)

    def as_dict(self) -> dict:
        return asdict(self)

    def within_fit(self, length: float) -> float:
        """A step length (leg lengths) brought into the range the fitted lines saw."""
        return float(np.clip(length, *self.fitted_lengths)) if self.fitted_lengths else float(length)

    def within_swings(self, swing: float) -> float:
        """A swing time (seconds) brought into the range the swing templates saw."""
        return float(np.clip(swing, *self.fitted_swings)) if self.fitted_swings else float(swing)


PAPER = Model(
    name="paper",
    foot_centre=0.5,
    foot_width_early=0.08,
    foot_width_late=0.08,
    foot_floor=0.0,
    foot_window="transition",
    clearance=(0.03, 0.1),
    com_bend=1.0,
    free_fall_gain=1.0,
    end_velocities=False,
    swing_time=(0.35, 0.15),
    push_share=0.5,
    provenance="Wu, Medina & Zordan 2008: c = 0.5, w = 0.08 (section 4), Bezier through the "
    "support foot and m2 = g sin(theta) (section 5), speed zero at both ends; clearance and "
    "swing time (not in the paper) as in the fitted model's defaults",
)

FITTED_FILE = "fitted_params.json"


def from_dict(data: dict) -> Model:
    """A Model from its fields (as :meth:`Model.as_dict` or ``stepcli fit`` write them; other keys ignored)."""
    fields = {k: data[k] for k in Model.__dataclass_fields__ if k in data}
    for name in ("clearance", "swing_time", "timing_before", "timing_after", "fitted_lengths", "fitted_swings",
                 "swing_ankle", "swing_toe", "gait_swing", "gait_stances", "gait_seam_gains"):
        if name in fields:
            fields[name] = _tuples(fields[name])
    return Model(**fields)


def _tuples(value):
    """Lists (the JSON's) as tuples, nested ones too: a Model is frozen and hashable."""
    return tuple(_tuples(v) for v in value) if isinstance(value, (list, tuple)) else value


def fitted() -> Model:
    """The fitted model from the packaged parameter file."""
    return from_dict(json.loads(resources.files("stepcli.data").joinpath(FITTED_FILE).read_text()))


def model(name: str) -> Model:
    """``"paper"`` or ``"fitted"``."""
    if name == "paper":
        return PAPER
    if name == "fitted":
        return fitted()
    raise UsageError(f"--model must be 'paper' or 'fitted', not '{name}'")
