"""An interactive 3D episode viewer: saved rollouts as one self-contained HTML page.

    auv3d view ROLLOUT.npz [ROLLOUT.npz ...] --out episode.html

The page shows the scene (the path, its waypoints and every obstacle), each rollout's
trajectory in its own colour and, under a time slider (with play / pause), each vehicle's pose
(its body axes: x forward, long; y starboard and z down, short) and the rays of its latest
sonar scan that hit something, inside the outline of the sonar's field of view. The view
rotates, zooms and pans with the mouse; a click on a legend entry hides a trace. Depth is
drawn down and the axes have equal scales, as in the static figures (`analysis.plotting`).

Self-contained: plotly's JavaScript is inlined in the page (about 4.8 MB), nothing is fetched
from the network, so the file opens offline and can be mailed. `viewer_div` gives the same
viewer as an HTML fragment without the library, for a page that inlines it once
(`plotly_js`; the report embeds one viewer per qualitative test that way).

Scene layers. What the scene draws is a list of layers, `SCENE_LAYERS`: functions from a
`Rollout` to plotly traces (the path and waypoints, spheres, cylinders, the seabed as a
surface). A new kind of object is one more function, registered once::

    from auv3d.analysis.viewer import register_scene_layer

    def buoys(ro):  # rollouts without any draw nothing
        return []

    register_scene_layer("buoys", buoys)

Layers draw from the first rollout (the viewer refuses rollouts of different scenes, as the
trajectory figure does) and are static: only the pose and sonar traces change with time.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np

from auv3d.analysis.plotting import _legend_labels, same_scene
from auv3d.analysis.rollout import Rollout
from auv3d.envs.render import _cylinder_frame, _unit_sphere
from auv3d.sensors.sonar import SonarConfig, ray_directions
from auv3d.vehicle.rotations import Rzyx
from auv3d.world.path import QPMIPath

__all__ = [
    "SCENE_LAYERS",
    "plotly_js",
    "register_scene_layer",
    "view_figure",
    "viewer_div",
    "write_viewer",
]

# Plotly's qualitative palette (D3): trajectories, poses and rays of one rollout share one.
COLOURS = ("#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b", "#e377c2",
           "#7f7f7f", "#bcbd22", "#17becf")  # fmt: skip
OBSTACLE_COLOUR = "#c0392b"
MAX_FRAMES = 150  # slider positions: the page's size grows with frames x rollouts
POSE_LENGTH_M = (4.0, 1.5, 1.5)  # drawn length of the body x, y, z axes [m]


def _go():
    try:
        import plotly.graph_objects as go
    except ImportError:  # pragma: no cover - plotly is a dependency
        raise ImportError("the viewer needs plotly: pip install plotly") from None
    return go


# --------------------------------------------------------------------------------------------
# Scene layers: static traces drawn from a rollout
# --------------------------------------------------------------------------------------------


def _path_layer(ro: Rollout) -> list:
    go = _go()
    path = QPMIPath(ro.waypoints)
    curve = path.position(np.linspace(0, path.length, 400))
    return [
        go.Scatter3d(x=curve[:, 0], y=curve[:, 1], z=curve[:, 2], mode="lines", name="path",
                     line={"color": "black", "width": 3, "dash": "dash"}),
        go.Scatter3d(x=ro.waypoints[:, 0], y=ro.waypoints[:, 1], z=ro.waypoints[:, 2],
                     mode="markers", name="waypoints", marker={"color": "black", "size": 3}),
    ]  # fmt: skip


def _mesh(vertices: list[np.ndarray], faces: list[np.ndarray], name: str):
    """One Mesh3d of many bodies (one trace for the dead end's 101 spheres, not 101)."""
    go = _go()
    offset, ijk = 0, []
    for v, f in zip(vertices, faces, strict=True):
        ijk.append(f + offset)
        offset += len(v)
    v, f = np.vstack(vertices), np.vstack(ijk)
    return go.Mesh3d(x=v[:, 0], y=v[:, 1], z=v[:, 2], i=f[:, 0], j=f[:, 1], k=f[:, 2],
                     color=OBSTACLE_COLOUR, opacity=0.35, name=name, showlegend=True,
                     flatshading=False, hoverinfo="name")  # fmt: skip


def _grid_faces(n_rows: int, n_cols: int) -> np.ndarray:
    """Triangles of a (n_rows, n_cols) grid of vertices, row-major."""
    r, c = np.meshgrid(np.arange(n_rows - 1), np.arange(n_cols - 1), indexing="ij")
    a = (r * n_cols + c).ravel()
    b, d = a + 1, a + n_cols
    return np.vstack([np.stack([a, b, d + 1], 1), np.stack([a, d + 1, d], 1)])


def _sphere_layer(ro: Rollout) -> list:
    centers = np.asarray(ro.obstacle_centers, dtype=float).reshape(-1, 3)
    radii = np.asarray(ro.obstacle_radii, dtype=float).reshape(-1)
    if len(radii) == 0:
        return []
    unit = _unit_sphere(20, 11)  # (3, n_v, n_u)
    n_v, n_u = unit.shape[1:]
    pts = unit.reshape(3, -1).T
    faces = _grid_faces(n_v, n_u)
    verts = [c + r * pts for c, r in zip(centers, radii, strict=True)]
    return [_mesh(verts, [faces] * len(verts), f"spheres ({len(radii)})")]


def _cylinder_layer(ro: Rollout) -> list:
    cyl = ro.cylinders
    if cyl.count == 0:
        return []
    n = 24
    ang = np.linspace(0.0, 2.0 * np.pi, n, endpoint=False)
    verts, faces = [], []
    k = np.arange(n)
    side = np.vstack([np.stack([k, (k + 1) % n, n + k], 1),
                      np.stack([(k + 1) % n, n + (k + 1) % n, n + k], 1)])  # fmt: skip
    caps = np.vstack([np.stack([np.full(n, 2 * n), (k + 1) % n, k], 1),
                      np.stack([np.full(n, 2 * n + 1), n + k, n + (k + 1) % n], 1)])  # fmt: skip
    for j in range(cyl.count):
        a, u, v = _cylinder_frame(cyl.axis[j])
        ring = np.cos(ang)[:, None] * u + np.sin(ang)[:, None] * v
        c, h, r = cyl.center[j], 0.5 * cyl.length[j], cyl.radius[j]
        verts.append(np.vstack([c - h * a + r * ring, c + h * a + r * ring, c - h * a, c + h * a]))
        faces.append(np.vstack([side, caps]))
    return [_mesh(verts, faces, f"cylinders ({cyl.count})")]


SEABED_NODES = 80  # at most this many height-map nodes per side in the page


def _seabed_layer(ro: Rollout) -> list:
    ter = ro.terrain
    if ter is None:
        return []
    x, y = ter.node_xy()
    sx, sy = max(1, -(-len(x) // SEABED_NODES)), max(1, -(-len(y) // SEABED_NODES))
    h = np.round(ter.heights[::sx, ::sy], 2)  # (x, y) nodes: NED down, as the z axis
    return [_go().Surface(x=np.round(x[::sx], 2), y=np.round(y[::sy], 2), z=h.T,
                          colorscale="Earth_r", showscale=False, opacity=0.75, name="seabed",
                          showlegend=True, hoverinfo="name")]  # fmt: skip


SceneLayer = Callable[[Rollout], list]
SCENE_LAYERS: dict[str, SceneLayer] = {
    "path": _path_layer,
    "spheres": _sphere_layer,
    "cylinders": _cylinder_layer,
    "seabed": _seabed_layer,
}


def register_scene_layer(name: str, layer: SceneLayer) -> None:
    """Add (or replace) a scene layer: `layer(rollout)` returns plotly traces (an empty list
    where the rollout has nothing of that kind). Drawn after the layers registered before."""
    SCENE_LAYERS[name] = layer


# --------------------------------------------------------------------------------------------
# Time-dependent traces: pose and sonar
# --------------------------------------------------------------------------------------------


def _segments(starts: np.ndarray, ends: np.ndarray) -> np.ndarray:
    """Line segments as one polyline with NaN breaks (plotly draws NaN as a gap): (3S, 3)."""
    s = np.empty((3 * len(starts), 3))
    s[0::3], s[1::3], s[2::3] = starts, ends, np.nan
    return s


def _sample(ro: Rollout, t: float) -> int:
    return int(min(np.searchsorted(ro.t, t - 1e-9), len(ro.t) - 1))


def _pose(ro: Rollout, t: float) -> np.ndarray:
    """The body axes at time t (the last sample once the episode has ended)."""
    x = ro.x[_sample(ro, t)]
    R_nb = Rzyx(x[3], x[4], x[5])
    p_n = x[:3]
    ends = p_n + (R_nb * np.asarray(POSE_LENGTH_M)).T  # columns of R_nb: body axes in {n}
    return _segments(np.broadcast_to(p_n, (3, 3)), ends)


def _sonar(ro: Rollout, t: float, stride: int = 1) -> np.ndarray:
    """The rays of the latest scan at time t that hit (every `stride`-th row and column), and
    the outline of the field of view (its four corner rays and its rim at full range). Empty
    where the rollout has no scans and once its episode has ended."""
    if len(ro.sonar) == 0 or len(ro.sonar_t) == 0 or t > ro.t[-1] + 1e-9:
        return np.zeros((0, 3))
    scan = int(np.searchsorted(ro.sonar_t, t + 1e-9)) - 1
    if scan < 0:
        return np.zeros((0, 3))
    range_m = float(ro.meta.get("sonar_range_m", 25.0))
    apex = float(ro.meta.get("sonar_apex_deg", 140.0))
    dist = ro.sonar[scan]
    cfg = SonarConfig(n_rows=dist.shape[0], n_cols=dist.shape[1], apex_deg=apex, range_m=range_m)
    x = ro.x[_sample(ro, float(ro.sonar_t[scan]))]
    d_n = ray_directions(cfg) @ Rzyx(x[3], x[4], x[5]).T  # (rows, cols, 3)
    p_n = x[:3]
    hit = dist < range_m
    hit[np.arange(len(hit)) % stride != 0] = False
    hit[:, np.arange(hit.shape[1]) % stride != 0] = False
    rays = _segments(np.broadcast_to(p_n, (int(hit.sum()), 3)), p_n + (dist[..., None] * d_n)[hit])
    rim = np.concatenate([d_n[0, :], d_n[:, -1], d_n[-1, ::-1], d_n[::-1, 0]]) * range_m + p_n
    corners = np.stack([d_n[0, 0], d_n[0, -1], d_n[-1, -1], d_n[-1, 0]]) * range_m + p_n
    outline = _segments(np.broadcast_to(p_n, (4, 3)), corners)
    return np.vstack([rays, outline, rim, [[np.nan] * 3]])


def _xyz(points: np.ndarray, decimals: int = 2) -> dict:
    p = np.round(np.asarray(points, dtype=float).reshape(-1, 3), decimals)
    return {"x": p[:, 0], "y": p[:, 1], "z": p[:, 2]}


# --------------------------------------------------------------------------------------------
# The figure
# --------------------------------------------------------------------------------------------


def view_figure(rollouts: Sequence[Rollout], title: str = "", max_frames: int = MAX_FRAMES,
                ray_stride: int = 1):  # fmt: skip
    """The viewer as a plotly Figure: scene layers, trajectories, and per slider position
    (at most `max_frames`, evenly spaced in time over the longest episode) each rollout's pose
    and the sonar rays that hit (every `ray_stride`-th row and column of the scan: 2 draws a
    quarter of them, for a smaller page). All rollouts must share one scene (`same_scene`)."""
    go = _go()
    rollouts = list(rollouts)
    if not rollouts:
        raise ValueError("no rollouts to view")
    first = rollouts[0]
    other = sorted({ro.scenario for ro in rollouts if not same_scene(first, ro)})
    if other:
        raise ValueError(f"rollouts of different scenes ({first.scenario} and "
                         f"{', '.join(other)}: other path or obstacles) cannot share one "
                         "viewer; view them separately")  # fmt: skip
    if ray_stride < 1:
        raise ValueError(f"ray_stride must be at least 1, got {ray_stride}")
    if max_frames < 2:
        raise ValueError(f"max_frames must be at least 2, got {max_frames}")
    labels = _legend_labels(rollouts)
    fig = go.Figure()
    for layer in SCENE_LAYERS.values():
        for trace in layer(first):
            fig.add_trace(trace)
    for i, (ro, label) in enumerate(zip(rollouts, labels, strict=True)):
        colour = COLOURS[i % len(COLOURS)]
        end = ro.meta.get("end_reason", "")
        fig.add_trace(go.Scatter3d(**_xyz(ro.x[:, :3]), mode="lines", legendgroup=label,
                                   name=f"{label} ({end})" if end else label,
                                   line={"color": colour, "width": 4}))  # fmt: skip
    t_end = max(float(ro.t[-1]) for ro in rollouts)
    times = np.linspace(0.0, t_end, min(max_frames, max(2, int(t_end / 0.1) + 1)))
    dynamic = []  # (rollout, kind) for each time-dependent trace, in order

    def traces_at(t: float) -> list:
        out = []
        for i, (ro, label) in enumerate(zip(rollouts, labels, strict=True)):
            colour = COLOURS[i % len(COLOURS)]
            out.append(go.Scatter3d(**_xyz(_pose(ro, t)), mode="lines", legendgroup=label,
                                    showlegend=False, name=f"{label}: pose",
                                    line={"color": colour, "width": 8}))  # fmt: skip
            rays = _xyz(_sonar(ro, t, ray_stride))
            out.append(go.Scatter3d(**rays, mode="lines", legendgroup=label, showlegend=False,
                                    name=f"{label}: sonar", opacity=0.6,
                                    line={"color": colour, "width": 1.5}))  # fmt: skip
        return out

    for trace in traces_at(0.0):
        fig.add_trace(trace)
        dynamic.append(len(fig.data) - 1)
    fig.frames = [go.Frame(data=traces_at(t), traces=dynamic, name=f"{k}")
                  for k, t in enumerate(times)]  # fmt: skip
    step_args = {"mode": "immediate", "frame": {"duration": 0, "redraw": True},
                 "transition": {"duration": 0}}  # fmt: skip
    slider = {
        "active": 0,
        "currentvalue": {"prefix": "t = ", "suffix": " s"},
        "pad": {"t": 30},
        "steps": [{"label": f"{t:.1f}", "method": "animate", "args": [[f"{k}"], step_args]}
                  for k, t in enumerate(times)],
    }  # fmt: skip
    play = {"frame": {"duration": 100, "redraw": True}, "fromcurrent": True,
            "transition": {"duration": 0}, "mode": "immediate"}  # fmt: skip
    pause = {"mode": "immediate", "frame": {"duration": 0}}
    buttons = {"type": "buttons", "direction": "left", "x": 0.0, "y": 0.0, "xanchor": "left",
               "yanchor": "top", "pad": {"t": 30, "r": 10}, "showactive": False,
               "buttons": [{"label": "play", "method": "animate", "args": [None, play]},
                           {"label": "pause", "method": "animate",
                            "args": [[None], pause]}]}  # fmt: skip
    fig.update_layout(
        title=title or first.scenario,
        height=720,
        margin={"l": 0, "r": 0, "t": 50, "b": 0},
        legend={"x": 0.0, "y": 1.0, "bgcolor": "rgba(255,255,255,0.7)"},
        scene={"aspectmode": "data",
               "xaxis": {"title": {"text": "north x [m]"}},
               "yaxis": {"title": {"text": "east y [m]"}},
               "zaxis": {"title": {"text": "down z [m]"}, "autorange": "reversed"},
               "camera": {"eye": {"x": -1.3, "y": -1.3, "z": 0.9}}},
        sliders=[{**slider, "x": 0.12, "len": 0.88}],
        updatemenus=[buttons],
    )  # fmt: skip
    return fig


def plotly_js() -> str:
    """plotly.js, to inline once in a page that holds `viewer_div` fragments."""
    from plotly.offline import get_plotlyjs

    return get_plotlyjs()


_CONFIG = {"displaylogo": False, "responsive": True}


def viewer_div(rollouts: Sequence[Rollout] | None = None, title: str = "",
               div_id: str | None = None, max_frames: int = MAX_FRAMES, ray_stride: int = 1,
               figure=None) -> str:  # fmt: skip
    """The viewer as an HTML fragment (a div and its script), without plotly.js: the page
    that holds it must inline `plotly_js()` before it. `figure`: a `view_figure` already
    built (then the other arguments but `div_id` are not used)."""
    fig = figure if figure is not None else view_figure(rollouts, title, max_frames, ray_stride)
    return fig.to_html(full_html=False, include_plotlyjs=False, div_id=div_id,
                       auto_play=False, config=_CONFIG)  # fmt: skip


def write_viewer(rollouts: Sequence[Rollout] | None, out: str | Path, title: str = "",
                 max_frames: int = MAX_FRAMES, ray_stride: int = 1,
                 figure=None) -> Path:  # fmt: skip
    """Write the viewer of `rollouts` (or the `view_figure` `figure`) as one self-contained
    HTML page, plotly.js inlined."""
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig = figure if figure is not None else view_figure(rollouts, title, max_frames, ray_stride)
    page = fig.to_html(full_html=True, include_plotlyjs=True, auto_play=False, config=_CONFIG)
    tmp = out.with_name(out.name + ".tmp")
    tmp.write_text(page, encoding="utf-8")
    tmp.replace(out)
    return out
