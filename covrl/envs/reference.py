"""A plain reference implementation of the contract in ``docs/model.md``: Python loops over
environments and agents, numpy over cells, float64 throughout.

It is written from that contract, independently of :mod:`covrl.envs.step`, and serves as the
oracle of the tests and the baseline of ``benchmarks/env_throughput.py``. Not for training.
"""

from __future__ import annotations

import numpy as np

from covrl.envs.params import NEVER, CoverageParams

MOVES = ((0, 1), (0, -1), (1, 0), (-1, 0), (0, 0))  # eq. (6): north, south, east, west, hold


class ReferenceCoverage:
    """State for ``B`` envs; ``step(actions [B, N])`` returns per-env dicts of outputs."""

    def __init__(self, params: CoverageParams, positions: np.ndarray):
        p = self.p = params
        self.pos = np.array(positions, dtype=np.int64).copy()  # [B, N, 2]
        b, n = self.pos.shape[:2]
        self.zeta = np.full((b, n, p.height, p.width), p.zeta0, dtype=np.float64)
        self.tau = np.full((b, n, p.height, p.width), NEVER, dtype=np.int64)
        self.k = 0
        ys, xs = np.mgrid[0:p.height, 0:p.width]
        self.cells = (xs, ys)
        self.free = ~np.array(p.obstacles, dtype=bool) if p.obstacles is not None \
            else np.ones((p.height, p.width), dtype=bool)

    @staticmethod
    def normalise(zeta):
        with np.errstate(over="ignore"):
            return np.where(zeta <= 1, zeta / (1 + zeta**10) ** 0.1,
                            1 / (1 + zeta ** -10.0) ** 0.1)

    def _sensed(self, q, i):
        xs, ys = self.cells
        return (xs - q[0]) ** 2 + (ys - q[1]) ** 2 <= self.p.sense_d2[i]

    def _components(self, adj):
        n = len(adj)
        label = [-1] * n
        for s in range(n):
            if label[s] >= 0:
                continue
            stack, label[s] = [s], s
            while stack:
                i = stack.pop()
                for j in range(n):
                    if adj[i][j] and label[j] < 0:
                        label[j] = s
                        stack.append(j)
        return label

    def step(self, actions):
        p = self.p
        self.k += 1
        k = self.k
        results = []
        for e in range(len(self.pos)):
            n = p.n_agents
            pos = self.pos[e]
            oob = np.zeros(n, dtype=bool)
            for i in range(n):
                dx, dy = MOVES[int(actions[e][i])]
                x, y = pos[i][0] + dx, pos[i][1] + dy
                if 0 <= x < p.width and 0 <= y < p.height and self.free[y, x]:
                    pos[i] = (x, y)
                else:
                    oob[i] = True
            d2 = lambda a, b: int((a[0] - b[0]) ** 2 + (a[1] - b[1]) ** 2)  # noqa: E731
            collided = np.array([any(d2(pos[i], pos[j]) <= p.collision_d2
                                     for j in range(n) if j != i) for i in range(n)])
            if p.collision_resolution:
                for i in range(1, n):
                    if any(tuple(pos[i]) == tuple(pos[j]) for j in range(i)):
                        x, y = pos[i]
                        if x + 1 < p.width and y + 1 < p.height and self.free[y + 1, x + 1]:
                            pos[i] = (x + 1, y + 1)
                        elif x - 1 >= 0 and y - 1 >= 0 and self.free[y - 1, x - 1]:
                            pos[i] = (x - 1, y - 1)
            adj = [[i != j and d2(pos[i], pos[j]) <= p.comm_d2 for j in range(n)]
                   for i in range(n)]
            label = self._components(adj)
            clusters = len(set(label))
            laplacian = np.diag(np.sum(adj, 1)) - np.array(adj, dtype=float)
            lambda2 = float(np.linalg.eigvalsh(laplacian)[1]) if n > 1 else 0.0
            if clusters > 1:
                lambda2 = 0.0
            if p.consensus == "component":
                hood = [[label[i] == label[j] for j in range(n)] for i in range(n)]
            else:
                hood = [[i == j or adj[i][j] for j in range(n)] for i in range(n)]
            sensed = [self._sensed(pos[i], i) for i in range(n)]
            old_zeta, old_tau = self.zeta[e].copy(), self.tau[e].copy()
            z_old = self.normalise(old_zeta)
            out = {k_: np.zeros(n) for k_ in
                   ("awareness_gain", "exploration", "connectivity", "boundary", "collision",
                    "awareness")}
            for i in range(n):
                members = [j for j in range(n) if hood[i][j]]
                zmax = np.max([old_zeta[j] for j in members], axis=0)
                gain = np.sum([p.betas[j] * sensed[j] for j in members], axis=0)
                self.zeta[e, i] = np.maximum((1 - np.asarray(p.alpha)) * zmax + gain,
                                             np.finfo(np.float32).tiny)
                any_sensed = np.any([sensed[j] for j in members], axis=0)
                tmax = np.max([old_tau[j] for j in members], axis=0)
                self.tau[e, i] = np.where(any_sensed, k, tmax)
                explore = sensed[i] & self.free & (old_tau[i] <= k - p.h_T)
                z_new = self.normalise(self.zeta[e, i])
                if p.reward == "awareness":
                    out["awareness"][i] = p.h_Z * np.mean(z_new[self.free])
                else:
                    out["awareness_gain"][i] = p.h_A * np.sum((z_new - z_old[i])[self.free])
                    out["exploration"][i] = p.h_E * explore.sum()
                out["connectivity"][i] = p.h_C if clusters == 1 else -p.h_D
                out["boundary"][i] = -p.h_B * oob[i]
                out["collision"][i] = -p.h_S * collided[i]
            out["reward"] = sum(out[t] for t in list(out))
            out.update(lambda2=lambda2, connected=clusters == 1, n_clusters=clusters,
                       collided=collided, truncated=k >= p.max_steps)
            results.append(out)
        return results
