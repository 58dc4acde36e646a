"""Index arithmetic over a store's node pointer, and stores rebuilt with other nodes.

See docs/design.md#neighbour-ablation and docs/design.md#plumbing-check.

A :class:`~giwt.data.store.GraphStore` holds graph g's nodes at ``node_ptr[g]`` to
``node_ptr[g + 1]`` (node 0 first, then the neighbours in stored order) and its edges
j -> 0 at the same range shifted down by g, one edge per neighbour. The helpers here keep
those two layouts in step when a study rewrites a store's neighbours.
"""

from __future__ import annotations

import numpy as np

from giwt.data.store import GraphStore


def neighbour_counts(node_ptr: np.ndarray) -> np.ndarray:
    """Neighbours of each graph of a store (its nodes minus node 0) from its node pointer.

    Raises:
        ValueError: a graph without node 0 (a pointer that decreases or stays).
    """
    counts = np.diff(np.asarray(node_ptr, dtype=np.int64)) - 1
    if (counts < 0).any():
        raise ValueError("node pointer with an empty graph: not a star-graph store")
    return counts


def node_slots(node_ptr: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The graph of every node and its slot within that graph (0 = node 0, the decider).

    Returns:
        Two (nodes,) int64 arrays: graph index and slot, node by node in store order.
    """
    ptr = np.asarray(node_ptr, dtype=np.int64)
    graph = np.repeat(np.arange(len(ptr) - 1), neighbour_counts(ptr) + 1)
    return graph, np.arange(int(ptr[-1]), dtype=np.int64) - ptr[graph]


def with_nodes(store: GraphStore, **columns: np.ndarray) -> GraphStore:
    """A new store with ``store``'s attributes and per-graph metadata and the node or edge
    ``columns`` given (``maps``, ``cell``, ``robot_ids``, ``dist``, ``bearing``,
    ``node_ptr``); every column not given is ``store``'s own array.

    Raises:
        TypeError: a name that is not a node or edge column.
    """
    store.finalize()
    names = ("maps", "cell", "robot_ids", "dist", "bearing", "node_ptr")
    unknown = sorted(set(columns) - set(names))
    if unknown:
        raise TypeError(f"with_nodes: not a node or edge column: {', '.join(unknown)}")
    kept = {name: getattr(store, name) for name in names}
    return GraphStore(attrs=dict(store.attrs), meta=dict(store.meta), **{**kept, **columns})


def append_neighbour(
    store: GraphStore,
    maps: np.ndarray,
    cell: np.ndarray,
    robot_ids: np.ndarray,
    dist: np.ndarray,
    bearing: np.ndarray,
) -> GraphStore:
    """``store`` with one more neighbour per graph, after the graph's last node (and its
    edge after the graph's last edge); every existing node and edge is kept as it is.

    Args:
        store: the graphs to extend.
        maps: (G, C, S, S) uint8 local map of each graph's new node.
        cell: (G,) its 7 x 7 cell index.
        robot_ids: (G,) its robot index.
        dist: (G,) its edge's distance to node 0 [m].
        bearing: (G,) its edge's bearing in node 0's goal frame [rad].

    Raises:
        ValueError: a column without one entry per graph, or maps of another size.
    """
    store.finalize()
    ptr = np.asarray(store.node_ptr, dtype=np.int64)
    n = len(ptr) - 1
    given = {"maps": maps, "cell": cell, "robot_ids": robot_ids, "dist": dist, "bearing": bearing}
    short = [k for k, v in given.items() if len(v) != n]
    if short:
        raise ValueError(f"append_neighbour: {', '.join(short)} not one entry per graph ({n})")
    if np.asarray(maps).shape[1:] != store.maps.shape[1:]:
        raise ValueError(
            f"append_neighbour: maps of shape {np.asarray(maps).shape[1:]}, "
            f"the store's are {store.maps.shape[1:]}"
        )
    ends = ptr[1:]  # after each graph's last node; its last edge ends at ends - (g + 1)
    edge_ends = ends - np.arange(1, n + 1)

    def put(column: np.ndarray, at: np.ndarray, new: np.ndarray) -> np.ndarray:
        return np.insert(column, at, np.asarray(new, dtype=column.dtype), axis=0)

    return with_nodes(
        store,
        maps=put(store.maps, ends, maps),
        cell=put(store.cell, ends, cell),
        robot_ids=put(store.robot_ids, ends, robot_ids),
        dist=put(store.dist, edge_ends, dist),
        bearing=put(store.bearing, edge_ends, bearing),
        node_ptr=ptr + np.arange(n + 1, dtype=np.int64),
    )
