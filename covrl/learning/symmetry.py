"""The square grid's symmetries, for learning from labelled states.

The coverage task looks the same after a mirror or a quarter turn of the whole domain: the
awareness, the positions and the links turn with it, and a move turns into the move of the
turned direction (eq. 6's north, south, east, west, hold). So every labelled state stands
for up to eight: the mirrors in x and y, and (on a square grid, W = H) the swap of x and y
with them, the dihedral group of the square. :func:`transform` maps a batch of what the
student reads and what it learns (its label, the teacher's scores of the moves, the shield's
mask, its last move) under one of them, and :func:`random_symmetry` draws one, so imitation
sees every state in every orientation without asking the teacher again.

Mirrored, a window flips in place (its centre is the agent), and so does the coarse view:
adaptive pooling's blocks are mirror-symmetric, so the pooled map turns exactly; the blocks
of the agent and of its mates (``x * c // W``) turn exactly where c divides W and H, else up
to one block off. Obstacles turn with the map, which the window's blocked channel carries.
"""

from __future__ import annotations

import torch
from tensordict import TensorDictBase

from covrl.baselines.teacher import LAST_MOVE, VALUE
from covrl.envs.grid import MOVES
from covrl.envs.shield import MASK

FLIP_X, FLIP_Y, SWAP = 1, 2, 4  # a symmetry is a bit mask of these, applied in this order
MOVE_KEYS = (("agents", "label"), LAST_MOVE)  # hold move indices (imitation's LABEL first)
MOVE_AXIS_KEYS = (MASK, VALUE)  # [..., 5] over the moves


def symmetries(width: int, height: int) -> list[int]:
    """The symmetries of a ``width x height`` grid: the four mirrors, and the four with the
    swap of x and y where the grid is square."""
    return list(range(8 if width == height else 4))


def move_image(symmetry: int) -> torch.Tensor:
    """``[5]``: the index of the move each move of eq. (6) becomes under ``symmetry``."""
    image = []
    for dx, dy in MOVES:
        dx, dy = (-dx if symmetry & FLIP_X else dx), (-dy if symmetry & FLIP_Y else dy)
        if symmetry & SWAP:
            dx, dy = dy, dx
        image.append(MOVES.index((dx, dy)))
    return torch.tensor(image)


def _views(view: torch.Tensor, symmetry: int) -> torch.Tensor:
    """A ``[..., C, rows (y), cols (x)]`` view under ``symmetry``."""
    if symmetry & FLIP_X:
        view = view.flip(-1)
    if symmetry & FLIP_Y:
        view = view.flip(-2)
    if symmetry & SWAP:
        view = view.transpose(-1, -2)
    return view


def transform(batch: TensorDictBase, symmetry: int, width: int, height: int) -> TensorDictBase:
    """A copy of ``batch`` (any of ``("agents", k)`` for k in ``local_view``,
    ``coarse_view``, ``position``, ``label``, ``last_move``, ``action_mask``,
    ``teacher_value``; the others are copied as they are) under ``symmetry``."""
    if symmetry & SWAP and width != height:
        raise ValueError(f"symmetry={symmetry} is not allowed on a {width} x {height} grid: "
                         f"swapping x and y needs a square grid")
    out = batch.clone()
    image = move_image(symmetry).to(batch.device)
    source = torch.argsort(image)  # out's move m is the input's move source[m]
    for key in MOVE_KEYS:
        if key in out.keys(True):
            out.set(key, image[out.get(key)])
    for key in MOVE_AXIS_KEYS:
        if key in out.keys(True):
            out.set(key, out.get(key)[..., source])
    position = out.get(("agents", "position"), None)
    if position is not None:
        x, y = position.unbind(-1)
        x = width - 1 - x if symmetry & FLIP_X else x
        y = height - 1 - y if symmetry & FLIP_Y else y
        out.set(("agents", "position"),
                torch.stack((y, x) if symmetry & SWAP else (x, y), -1))
    if ("agents", "local_view") in out.keys(True):
        out.set(("agents", "local_view"), _views(out.get(("agents", "local_view")), symmetry))
    if ("agents", "coarse_view") in out.keys(True):
        out.set(("agents", "coarse_view"), _views(out.get(("agents", "coarse_view")), symmetry))
    return out


def random_symmetry(width: int, height: int) -> int:
    """One of :func:`symmetries`, uniformly (torch's default generator)."""
    choices = symmetries(width, height)
    return choices[int(torch.randint(len(choices), (1,)))]
