"""Frames (uint8 RGB) of one env of a :class:`~covrl.envs.CoverageEnv`, and GIFs of rollouts.

A frame shows an agent's normalised awareness map Z of (7) (or the max over agents) as a heat
map, the sensing disks of (2), the communication links of section II-A (green when the whole
graph is connected, red otherwise) and the agents with their index (grey once failed). Axes
are in metres; cell ``(x, y)`` covers ``[x mu, (x + 1) mu] x [y mu, (y + 1) mu]``.

Drawing goes through matplotlib's Agg canvas on a :class:`~matplotlib.figure.Figure` that is
never registered with pyplot, so no screen and no global figure state are involved. A
:class:`FrameRenderer` builds its artists once, draws the static parts once, and per frame
only updates and redraws the parts that change, which keeps a 500-frame GIF to seconds.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.collections import LineCollection
from matplotlib.figure import Figure
from matplotlib.patches import Circle
from PIL import Image
from tensordict import TensorDictBase

from covrl.atomic import write_atomic
from covrl.envs import graph, physics
from covrl.envs.coverage import working_agents

CONNECTED_COLOUR = (0.10, 0.75, 0.10)
DISCONNECTED_COLOUR = (0.90, 0.10, 0.10)
SENSING_COLOUR = (1.00, 0.55, 0.00)
AGENT_COLOUR = (0.0, 0.0, 0.0)
FAILED_COLOUR = (0.55, 0.55, 0.55)
AWARENESS_CMAP = "Blues"  # white -> dark blue: green and red links stand out on every Z
DPI = 100
MAP_INCHES = 4.0  # the longer side of the map


class FrameRenderer:
    """One reusable figure for the frames of one env. Use as a context manager, or call
    :meth:`close`.

    ``env`` gives the geometry: ``grid_size``, ``cell_size``, ``sensing_radii``, ``n_agents``
    and ``params.comm_d2`` (links are decided exactly as in :func:`graph.graph`).
    """

    def __init__(self, env):
        self.width, self.height = env.params.grid_size
        self.mu = env.params.cell_size
        self.n_agents = env.n_agents
        self.comm_d2 = env.params.comm_d2
        self.fig, self.ax = self._layout()
        self.canvas = FigureCanvasAgg(self.fig)
        self._make_artists(env.params.sensing_radii)
        self._draw_obstacles(env.params.obstacles)

    def _layout(self):
        longer = max(self.width, self.height)
        map_w = max(MAP_INCHES * self.width / longer, 1.0)
        map_h = max(MAP_INCHES * self.height / longer, 1.0)
        left, bottom, top, gap, bar, right = 0.75, 0.55, 0.45, 0.15, 0.15, 0.8
        fig_w, fig_h = left + map_w + gap + bar + right, bottom + map_h + top
        # Fixed axes rectangles instead of a layout engine: the map sits on the same pixels in
        # every frame, which is what lets `pixel` map metres to a row and column.
        fig = Figure(figsize=(fig_w, fig_h), dpi=DPI)
        ax = fig.add_axes((left / fig_w, bottom / fig_h, map_w / fig_w, map_h / fig_h))
        self.cax = fig.add_axes(((left + map_w + gap) / fig_w, bottom / fig_h, bar / fig_w,
                                 map_h / fig_h))
        return fig, ax

    def _make_artists(self, sensing_radii: tuple[float, ...]) -> None:
        ax, w, h, mu = self.ax, self.width, self.height, self.mu
        self.image = ax.imshow(np.zeros((h, w)), origin="lower", extent=(0, w * mu, 0, h * mu),
                               cmap=AWARENESS_CMAP, vmin=0.0, vmax=1.0,
                               interpolation="nearest")
        self.fig.colorbar(self.image, cax=self.cax, label="normalised awareness Z")
        ax.set_xlim(0, w * mu)
        ax.set_ylim(0, h * mu)
        ax.set_aspect("equal", adjustable="box")
        ax.set_xlabel("x (m)")
        ax.set_ylabel("y (m)")
        self.disks = [ax.add_patch(Circle((0, 0), radius, fill=False, lw=1.2,
                                          ls="--", ec=SENSING_COLOUR, zorder=2))
                      for radius in sensing_radii]
        self.links = ax.add_collection(LineCollection([], linewidths=2.5, zorder=3))
        self.markers = ax.scatter(np.zeros(self.n_agents), np.zeros(self.n_agents), s=150,
                                  c=[AGENT_COLOUR] * self.n_agents, edgecolors="white",
                                  linewidths=1.0, zorder=4)
        self.labels = [ax.text(0, 0, str(i), color="white", fontsize=7.5,
                               fontweight="bold", ha="center",
                               va="center", zorder=5) for i in range(self.n_agents)]
        self.title = ax.set_title("", fontsize=9)
        # Blitting: draw the static parts (axes, ticks, colourbar) once, then per frame only
        # the artists that change, over a copy of that background. The spines go last because
        # the heat map would cover them.
        self.animated = [self.image, *self.disks, self.links, self.markers, *self.labels,
                         self.title, *ax.spines.values()]
        for artist in self.animated:
            artist.set_animated(True)
        self.canvas.draw()
        self.background = self.canvas.copy_from_bbox(self.fig.bbox)

    def draw(self, td: TensorDictBase, env_index: int = 0, agent: int | None = None,
             step: int | None = None) -> np.ndarray:
        """The frame of env ``env_index`` of one step's tensordict, ``[h, w, 3]`` uint8.

        ``td`` holds ``("agents", "position") [B, N, 2]`` and ``("agents", "awareness")
        [B, N, H, W]`` (raw zeta), and may hold ``("agents", "alive") [B, N, 1]``: failed
        agents are drawn grey, without disk or links. ``agent=None`` shows the max over agents
        of Z, an int that agent's Z. ``step`` goes into the title when given.
        """
        position = td.get(("agents", "position"))
        b = position.shape[0]
        if not 0 <= env_index < b:
            raise ValueError(f"env_index={env_index} is not allowed: env_index must be in "
                             f"0..{b - 1}")
        if agent is not None and not 0 <= agent < self.n_agents:
            raise ValueError(f"agent={agent} is not allowed: agent must be None (max over "
                             f"agents) or in 0..{self.n_agents - 1}")
        position = position[env_index:env_index + 1].long().cpu()
        z = physics.normalise(td.get(("agents", "awareness"))[env_index].float().cpu())
        z_map = z.amax(0) if agent is None else z[agent]

        alive = working_agents(td)[env_index:env_index + 1].cpu()
        adjacency, _, connected = graph.graph(position, self.comm_d2, alive)
        lambda2 = graph.fiedler(adjacency, connected, alive).item()

        centre = (position[0].numpy() + 0.5) * self.mu  # [N, 2] metres
        i, j = np.nonzero(np.triu(adjacency[0].numpy(), 1))
        self.links.set_segments(np.stack((centre[i], centre[j]), 1))
        self.links.set_color(CONNECTED_COLOUR if connected.item() else DISCONNECTED_COLOUR)
        self.image.set_data(z_map.numpy())
        self.markers.set_offsets(centre)
        self.markers.set_facecolors([AGENT_COLOUR if a else FAILED_COLOUR for a in alive[0]])
        for disk, label, c, a in zip(self.disks, self.labels, centre, alive[0], strict=True):
            disk.set_center(c)
            disk.set_visible(bool(a))
            label.set_position(c)
        shown = "max over agents" if agent is None else f"agent {agent}"
        when = "" if step is None else f"k = {step}   "
        self.title.set_text(f"{when}λ₂ = {lambda2:.3f}   mean Z = {z_map.mean().item():.3f}"
                            f"   ({shown})")
        self.canvas.restore_region(self.background)
        for artist in self.animated:
            self.ax.draw_artist(artist)
        return np.asarray(self.canvas.buffer_rgba())[..., :3].copy()

    def _draw_obstacles(self, obstacles) -> None:
        """Blocked cells in dark grey, over the heat map, in every frame."""
        if obstacles is None:
            return
        blocked = np.ma.masked_where(~np.array(obstacles, dtype=bool), np.ones((self.height,
                                                                            self.width)))
        artist = self.ax.imshow(blocked, origin="lower", cmap="Greys", vmin=0.0, vmax=1.4,
                                extent=(0, self.width * self.mu, 0, self.height * self.mu),
                                interpolation="nearest", zorder=1.5, animated=True)
        self.animated.insert(self.animated.index(self.image) + 1, artist)
        self.canvas.draw()
        self.background = self.canvas.copy_from_bbox(self.fig.bbox)

    def pixel(self, x: float, y: float) -> tuple[int, int]:
        """The ``(row, column)`` of the frame's pixel at the point ``(x, y)`` in metres."""
        px, py = self.ax.transData.transform((x, y))
        return int(self.canvas.get_width_height()[1] - py), int(px)

    def close(self) -> None:
        self.fig.clear()

    def __enter__(self) -> FrameRenderer:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def render_frame(td: TensorDictBase, env, env_index: int = 0, agent: int | None = None,
                 step: int | None = None) -> np.ndarray:
    """One frame ``[h, w, 3]`` uint8; see :meth:`FrameRenderer.draw`. For many frames, reuse
    a :class:`FrameRenderer` (or call :func:`save_gif`)."""
    with FrameRenderer(env) as renderer:
        return renderer.draw(td, env_index, agent, step)


def save_gif(rollout: TensorDictBase, env, path, env_index: int = 0, fps: float = 10,
             every: int = 1, agent: int | None = None) -> int:
    """Write an animated GIF of env ``env_index`` of a rollout ``[B, T]`` (as returned by
    ``env.rollout``); returns the number of frames, ``ceil(T / every)``.

    Frame ``t`` shows ``rollout["next"][:, t]``, the state after step ``k = t + 1`` (counted
    from the rollout's start and restarted after each ``done``, so the rollout should begin at
    a reset). Written atomically: ``path`` never holds a partial GIF.
    """
    if every < 1:
        raise ValueError(f"every={every} is not allowed: every must be >= 1")
    if fps <= 0:
        raise ValueError(f"fps={fps} is not allowed: fps must be > 0")
    nxt = rollout.get("next")
    b, n_steps = nxt.shape[:2]
    if not 0 <= env_index < b:
        raise ValueError(f"env_index={env_index} is not allowed: env_index must be in "
                         f"0..{b - 1}")
    done = nxt.get("done").reshape(b, n_steps)[env_index].tolist()
    step, steps = 1, []
    for t in range(n_steps):
        steps.append(step)
        step = 1 if done[t] else step + 1

    frames = range(0, n_steps, every)

    def write(tmp: Path) -> None:
        with FrameRenderer(env) as renderer:
            # Each frame palettes itself as it comes (one byte a pixel is held until the file
            # is written), by Pillow's fast octree: 6x faster than its default median cut,
            # which took 40% of a 250-frame GIF, and off by ~2 of 255 per channel on average.
            # Pillow would merge identical consecutive frames; the step in the title keeps
            # every frame distinct.
            images = [Image.fromarray(renderer.draw(nxt[:, t], env_index, agent, steps[t]))
                      .quantize(256, method=Image.Quantize.FASTOCTREE) for t in frames]
        images[0].save(tmp, format="GIF", save_all=True, append_images=images[1:],
                       duration=1000 / fps, loop=0)

    write_atomic(Path(path), write)
    return len(frames)
