"""A picture of the quarter car on its road for ``render_mode="rgb_array"`` (no display)."""

from __future__ import annotations

import numpy as np

#: vertical motions are drawn this many times larger than the geometry, to be visible
EXAGGERATION = 5.0


def draw_quarter_car(task, env: int = 0) -> np.ndarray:
    """RGB array (H, W, 3) of env ``env``: road ahead and behind, wheel, spring, body, and
    live figures (harvested power, W_k comfort so far, load)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    from matplotlib.patches import Circle, Rectangle

    sim = task.sim
    span = np.linspace(-4.0, 4.0, 161)
    road = EXAGGERATION * sim.road_ahead_m(env, span)
    state = sim.car_state(env)
    z_s, z_u = EXAGGERATION * state["body_m"], EXAGGERATION * state["wheel_m"]
    power = sim.sensor(env, "harvested_power_w")
    t_now = sim.car_time_s(env)
    stats = sim.sums()
    t = max(stats.duration_s[env], 1e-9)
    a_w = float(np.sqrt(stats.sum_weighted_accel_sq[env] / t))
    mean_power = float(stats.energies_j["harvested"][env] / t)

    fig = Figure(figsize=(6.4, 4.0), dpi=80)
    canvas = FigureCanvasAgg(fig)  # its own canvas: pyplot and the global backend untouched
    ax = fig.subplots()
    ax.fill_between(span, road - 1.0, road, color="0.55")
    wheel_y = z_u + 0.3
    ax.add_patch(Circle((0.0, wheel_y), 0.3, color="0.15"))
    body_y = z_s + 0.9
    ax.add_patch(Rectangle((-1.2, body_y), 2.4, 0.45, color="tab:blue"))
    coil = np.linspace(wheel_y, body_y, 15)
    ax.plot(0.25 * (-1) ** np.arange(15) + 0.6, coil, color="k", lw=1.5)
    ax.plot([-0.6, -0.6], [wheel_y, body_y], color="tab:orange", lw=6)  # the RSA
    ax.text(-3.9, 2.2, f"harvested {power:7.1f} W (mean {mean_power:.1f} W)", fontsize=9)
    ax.text(-3.9, 1.95, f"a_w so far {a_w:.3f} m/s²   t = {t_now:.2f} s", fontsize=9)
    ax.text(
        -3.9,
        1.7,
        f"class {task.road_class[env]}, {sim.car_speed_m_s(env):.1f} m/s "
        f"(vertical motion x{EXAGGERATION:g})",
        fontsize=9,
    )
    ax.set_xlim(-4, 4)
    ax.set_ylim(-0.6, 2.4)
    ax.set_aspect("equal")
    ax.axis("off")
    fig.tight_layout()
    canvas.draw()
    return np.asarray(canvas.buffer_rgba())[:, :, :3].copy()
