"""Pictures of an environment's state: the muscle with its load, the joint with its two muscles.

Drawn with matplotlib's object API on an Agg canvas (no ``pyplot`` state is
touched, so rendering has no global side effect); ``"human"`` shows the
same picture in a pyplot window where a display exists.

References
----------
Tondu 2014, Figure 3 (the rig) and Section 4 (the antagonistic pair).
"""

from __future__ import annotations

import math
import warnings

import numpy as np

from ..errors import DisplayWarning

__all__ = ["Canvas", "draw_muscle", "draw_joint", "has_display", "HumanWindow"]

SIZE_PX = (240, 320)
"""Height and width of a frame, pixels."""


class Canvas:
    """One reusable figure of ``SIZE_PX`` pixels (created on first use)."""

    def __init__(self) -> None:
        self._fig = None

    def axes(self):
        """A cleared axes filling the figure (data coordinates: -1..1 wide, -1..1 high)."""
        if self._fig is None:
            from matplotlib.backends.backend_agg import FigureCanvasAgg
            from matplotlib.figure import Figure

            h, w = SIZE_PX
            self._fig = Figure(figsize=(w / 80.0, h / 80.0), dpi=80)
            FigureCanvasAgg(self._fig)
            self._ax = self._fig.add_axes((0.0, 0.0, 1.0, 1.0))
        ax = self._ax
        ax.clear()
        ax.set_xlim(-1.0, 1.0)
        ax.set_ylim(-1.0, 1.0)
        ax.set_axis_off()
        return ax

    def frame(self) -> np.ndarray:
        """The drawn figure as an RGB array of shape ``(height, width, 3)``, uint8."""
        self._fig.canvas.draw()
        return np.asarray(self._fig.canvas.buffer_rgba())[..., :3].copy()


def _pressure_colour(p: float, p_max: float):
    a = min(max(p / p_max, 0.0), 1.0) if p_max > 0 else 0.0
    return (0.2 + 0.8 * a, 0.3, 1.0 - 0.8 * a)


def draw_muscle(canvas: Canvas, *, x: float, x_ref: float, x_max: float, p: float, p_max: float) -> np.ndarray:
    """The muscle hanging from the top bar, shortened by its contraction ``x`` (m), with the load and the target.

    ``x_max`` (m) is the stroke; ``p``, ``p_max`` (Pa) colour the muscle.
    """
    ax = canvas.axes()
    top, rest = 0.85, 1.2  # the muscle at rest spans 1.2 units
    scale = 0.6 / max(x_max, 1e-9)  # the whole stroke spans 0.6 units
    bottom = top - rest + scale * max(x, 0.0)
    ax.plot([-0.6, 0.6], [top, top], color="0.2", lw=4)
    ax.add_patch(_rect(-0.12, bottom, 0.24, top - bottom, _pressure_colour(p, p_max)))
    ax.add_patch(_rect(-0.25, bottom - 0.3, 0.5, 0.3, (0.45, 0.45, 0.45)))
    y_ref = top - rest + scale * x_ref
    ax.plot([-0.5, 0.5], [y_ref, y_ref], color="tab:green", lw=1.5, ls="--")
    ax.text(-0.95, -0.95, f"x = {x * 1e3:.1f} mm  ref {x_ref * 1e3:.1f} mm  p = {p / 1e5:.2f} bar", fontsize=7)
    return canvas.frame()


def draw_joint(canvas: Canvas, *, theta: float, theta_ref: float, p1: float, p2: float, p_max: float) -> np.ndarray:
    """The link at angle ``theta`` (rad, 0 down, positive counter-clockwise), the target, both muscles' pressures."""
    ax = canvas.axes()
    for angle, colour, lw in ((theta_ref, "tab:green", 1.5), (theta, "0.2", 5)):
        ax.plot([0.0, 0.75 * math.sin(angle)], [0.2, 0.2 - 0.75 * math.cos(angle)], color=colour, lw=lw,
                ls="--" if lw < 2 else "-")
    ax.add_patch(_rect(-0.9, 0.5, 0.2, 0.4 * min(max(p1 / p_max, 0.0), 1.0), _pressure_colour(p1, p_max)))
    ax.add_patch(_rect(0.7, 0.5, 0.2, 0.4 * min(max(p2 / p_max, 0.0), 1.0), _pressure_colour(p2, p_max)))
    ax.text(-0.95, -0.95, f"theta = {theta:.3f} rad  ref {theta_ref:.3f}  p1 {p1 / 1e5:.2f}  p2 {p2 / 1e5:.2f} bar",
            fontsize=7)
    return canvas.frame()


def _rect(x, y, w, h, colour):
    from matplotlib.patches import Rectangle

    return Rectangle((x, y), w, h, color=colour)


def has_display() -> bool:
    """True if matplotlib has an interactive backend (a window can open); warns (:class:`DisplayWarning`) if not."""
    import matplotlib

    backend = matplotlib.get_backend().lower()
    if backend in ("agg", "pdf", "svg", "ps", "cairo", "template") or backend.endswith("inline"):
        warnings.warn(f"render_mode 'human' shows nothing: matplotlib's backend {backend!r} has no window "
                      "(no display); use render_mode='rgb_array' for frames", DisplayWarning, stacklevel=3)
        return False
    return True


class HumanWindow:
    """A pyplot window showing frames (``render_mode="human"``)."""

    def __init__(self) -> None:
        self._img = None

    def show(self, frame: np.ndarray, fps: float) -> None:
        """Show ``frame`` and let the window draw for one frame time (s)."""
        import matplotlib.pyplot as plt

        if self._img is None:
            fig = plt.figure("mckibben")
            self._img = fig.add_axes((0, 0, 1, 1)).imshow(frame)
            self._img.axes.set_axis_off()
        else:
            self._img.set_data(frame)
        plt.pause(1.0 / fps)

    def close(self) -> None:
        """Close the window."""
        import matplotlib.pyplot as plt

        if self._img is not None:
            plt.close(self._img.figure)
            self._img = None
