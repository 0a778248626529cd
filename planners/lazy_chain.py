"""A lazy roadmap over a sampler's configurations: the shortest collision-free chain of straight
segments from start to goal, checking only what lies on candidate chains (LazyPRM's idea, Bohlin and
Kavraki 2000, over learned samples instead of uniform ones).

The graph: start, goal and the drawn configurations; each joined to its ``neighbours`` nearest
(Euclidean, joint space), plus the straight segment start -> goal, which is tried before anything is
drawn (no inference for a query whose straight segment is free); configurations are drawn in rounds.
Repeatedly: the shortest chain by length among the edges and nodes not yet found invalid; its nodes
are checked (one validity check each), then its edges from both ends inward (OMPL's discrete motion
check at the planning resolution); the first invalid node or edge is removed and the search repeats.
Nothing off the candidate chains is checked, so a sampler whose configurations lie near a solution
costs few checks.

Seed chains (``chains``: e.g. the interior states of remembered paths, ``learning.retrieval``) join the
roadmap before anything is drawn, each as a chain start -> its states -> goal (those edges added
besides the nearest-neighbour ones), so the search tries them right after the straight segment.
Edges are checked in one call where the checker declares whole-edge checks (``abilities.edge_checks``:
the same states, both ends included), else state by state from Python.
"""

from __future__ import annotations

import heapq
import math
from dataclasses import dataclass

import numpy as np

#: Valid, invalid, unknown (node validity and edge validity).
_UNKNOWN, _VALID, _INVALID = 0, 1, 2


@dataclass
class ChainStats:
    """What one search did: configurations drawn, chains tried, nodes and edges checked."""

    drawn: int = 0
    chains: int = 0
    node_checks: int = 0
    edge_checks: int = 0


def lazy_chain(checker, sampler, start: np.ndarray, goal: np.ndarray, resolution: float,
               rounds: tuple[int, ...] = (64, 192), neighbours: int = 8, max_chains: int = 200,
               stats: ChainStats | None = None, chains=None) -> np.ndarray | None:
    """The chain (k, dof) rad from exactly ``start`` to exactly ``goal`` whose segments are valid at
    ``resolution`` rad, or None when the drawn configurations hold none (or ``max_chains`` were tried).

    The straight segment is tried first, before anything is drawn; then each round of ``rounds`` draws
    that many configurations from ``sampler`` into the roadmap (what was found invalid stays known).
    ``chains``: seed chains, each (m, dof) rad of interior states, joined start -> states -> goal in the
    first roadmap and tried in order right after the straight segment, before any draw; None (the
    default): the sampler's ``chains`` attribute when it has one, read only once the straight segment
    is found blocked."""
    stats = stats if stats is not None else ChainStats()
    # the straight segment first: nothing is drawn nor retrieved for a query whose segment is free
    stats.chains += 1
    stats.edge_checks += 1
    if segment_valid(checker, np.asarray(start, float), np.asarray(goal, float), resolution):
        return np.vstack([start, goal]).astype(float)
    chains = getattr(sampler, "chains", ()) if chains is None else chains
    nodes = np.vstack([start, goal]).astype(float)
    node_state = [_VALID, _VALID]  # a list: the search reads it element by element
    edge_state: dict[tuple[int, int], int] = {(0, 1): _INVALID}
    extra: list[tuple[int, int]] = []  # the seed chains' own edges
    seeds = []  # each seed chain, tried in order before any search
    for chain in chains:
        chain = np.asarray(chain, dtype=float).reshape(-1, len(start))
        if not len(chain):
            continue
        ids = [0, *range(len(nodes), len(nodes) + len(chain)), 1]
        extra += list(zip(ids[:-1], ids[1:]))
        seeds.append(ids)
        nodes = np.vstack([nodes, chain])
        node_state += [_UNKNOWN] * len(chain)
    for draws in (0, *rounds):
        if draws:
            drawn = np.asarray(sampler.draw(draws), dtype=float).reshape(-1, len(start))
            stats.drawn += len(drawn)
            nodes = np.vstack([nodes, drawn])
            node_state += [_UNKNOWN] * len(drawn)
        graph = _graph(nodes, neighbours, edge_state, extra)
        if not draws:
            for ids in seeds:
                stats.chains += 1
                if (_check_nodes(checker, nodes, ids, node_state, stats)
                        and _check_edges(checker, nodes, ids, edge_state, graph, resolution, stats)):
                    return nodes[ids]
        chain = _search(checker, nodes, node_state, graph, edge_state, resolution, max_chains, stats)
        if chain is not None:
            return chain
    return None


def _graph(nodes: np.ndarray, neighbours: int, edge_state: dict, extra=()) -> tuple[list[dict[int, float]], list[float]]:
    """Each node joined to its nearest ``neighbours``, start (0) to goal (1), the ``extra`` edges (node
    index pairs), minus known-invalid edges: per node {neighbour: edge length (rad)}; and each node's
    distance to the goal (the search's heuristic)."""
    n = len(nodes)
    dist = np.linalg.norm(nodes[:, None, :] - nodes[None, :, :], axis=-1)
    k = min(neighbours, n - 1)
    np.fill_diagonal(dist, np.inf)  # a node is not its own neighbour
    near = np.argpartition(dist, k - 1, axis=1)[:, :k]
    lengths = np.take_along_axis(dist, near, axis=1).tolist()
    adjacency: list[dict[int, float]] = [{} for _ in range(n)]
    for i, (js, ws) in enumerate(zip(near.tolist(), lengths)):
        for j, w in zip(js, ws):
            adjacency[i][j] = adjacency[j][i] = w
    for a, b in [(0, 1), *extra]:
        if a != b:
            adjacency[a][b] = adjacency[b][a] = float(dist[a, b])
    for (a, b), state in edge_state.items():
        if state == _INVALID:
            adjacency[a].pop(b, None)
            adjacency[b].pop(a, None)
    to_goal = dist[:, 1].copy()
    to_goal[1] = 0.0
    return adjacency, to_goal.tolist()


def _search(checker, nodes, node_state, graph, edge_state, resolution, max_chains, stats):
    """Lazy shortest-chain search on one roadmap (``node_state`` is updated in place): the chain, or
    None when no candidate is left."""
    for _ in range(max_chains):
        chain = _shortest(*graph, node_state, 0, 1)
        if chain is None:
            break
        stats.chains += 1
        if not _check_nodes(checker, nodes, chain, node_state, stats):
            continue
        if _check_edges(checker, nodes, chain, edge_state, graph, resolution, stats):
            return nodes[chain]
    return None


def _check_nodes(checker, nodes, chain, node_state, stats) -> bool:
    is_valid = checker.is_valid
    for i in chain:
        if node_state[i] == _UNKNOWN:
            stats.node_checks += 1
            node_state[i] = _VALID if is_valid(nodes[i]) else _INVALID
        if node_state[i] == _INVALID:
            return False
    return True


def _check_edges(checker, nodes, chain, edge_state, graph, resolution, stats) -> bool:
    edges = list(zip(chain[:-1], chain[1:]))
    order = [e for pair in zip(edges, reversed(edges)) for e in pair][:len(edges)]  # from both ends inward
    for a, b in order:
        key = (min(a, b), max(a, b))
        state = edge_state.get(key, _UNKNOWN)
        if state == _UNKNOWN:
            stats.edge_checks += 1
            state = _VALID if segment_valid(checker, nodes[a], nodes[b], resolution) else _INVALID
            edge_state[key] = state
        if state == _INVALID:
            graph[0][a].pop(b, None)
            graph[0][b].pop(a, None)
            return False
    return True


def segment_valid(checker, a: np.ndarray, b: np.ndarray, resolution: float) -> bool:
    """OMPL's discrete motion check: states at most ``resolution`` rad apart (Euclidean) between the two
    (valid) ends, in bisection order (midpoint first), so a blocked segment is found early; one
    ``edge_valid`` call (the same states and the ends, raked) where the checker declares it."""
    if checker.abilities.edge_checks:
        return checker.edge_valid(a, b, resolution)
    is_valid = checker.is_valid
    steps = int(np.ceil(np.linalg.norm(b - a) / resolution))
    for i in _bisection(steps):
        if not is_valid(a + (b - a) * (i / steps)):
            return False
    return True


def _bisection(steps: int) -> list[int]:
    """Interior indices 1 .. steps-1, coarse to fine (the midpoint, then the quarter points, ...)."""
    order, seen, queue = [], set(), [(0, steps)]
    while queue:
        lo, hi = queue.pop(0)
        mid = (lo + hi) // 2
        if mid in (lo, hi) or mid in seen:
            continue
        seen.add(mid)
        order.append(mid)
        queue += [(lo, mid), (mid, hi)]
    return order


def _shortest(adjacency, to_goal, node_state, source: int, target: int) -> list[int] | None:
    """A* (Euclidean distance to the goal: admissible, so the chain is a shortest one) over nodes not
    known invalid; the node list source .. target, or None."""
    best = {source: 0.0}
    previous: dict[int, int] = {}
    heap = [(to_goal[source], 0.0, source)]
    done = set()
    while heap:
        _, d, i = heapq.heappop(heap)
        if i == target:
            chain = [target]
            while chain[-1] != source:
                chain.append(previous[chain[-1]])
            return chain[::-1]
        if i in done:
            continue
        done.add(i)
        for j, w in adjacency[i].items():
            if j in done or node_state[j] == _INVALID:
                continue
            nd = d + w
            if nd < best.get(j, math.inf):
                best[j], previous[j] = nd, i
                heapq.heappush(heap, (nd + to_goal[j], nd, j))
    return None
