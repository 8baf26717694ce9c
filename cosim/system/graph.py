"""The exchange order of a system and its algebraic loops, from the connections and the direct feedthrough
of each component (an FMU's ModelStructure output dependencies; a block's outputs depend on its inputs).

* :func:`algebraic_loop`: a cycle of connections and direct-feedthrough paths (``a.y -> b.u``, ``b.u`` feeds
  ``b.y`` directly, ``b.y -> a.u``, ``a.u`` feeds ``a.y``): under Gauss-Seidel there is no order in which
  every component reads values of the same instant, so the loader refuses it; Jacobi breaks it (everyone
  reads the previous grid point).
* :func:`derive_order`: the Gauss-Seidel order when the file gives none. A component runs after every block
  it reads from and after every FMU whose output it reads through a direct feedthrough (that output
  reflects this grid point's inputs); a block reading an FMU output that has no direct feedthrough runs
  before that FMU (it then sees the FMU's value at t_n, as the quadrotor's controller sees the plant);
  other ties keep the file's order.
"""

from __future__ import annotations


def variable_graph(components, connections, feedthrough) -> dict[str, list[str]]:
    """``"comp.var" -> ["comp.var", ...]``: connections (output -> input) and, inside each component, its
    direct feedthrough (input -> output). ``feedthrough[comp]``: {output: set of inputs}."""
    g: dict[str, list[str]] = {}
    for c in connections:
        g.setdefault(c.source, []).append(c.target)
    for comp in components:
        for out, ins in feedthrough.get(comp, {}).items():
            for i in sorted(ins):
                g.setdefault(f"{comp}.{i}", []).append(f"{comp}.{out}")
    return g


def find_cycle(graph: dict[str, list[str]]) -> list[str] | None:
    """One cycle of ``graph`` as [n0, n1, ..., n0], or None (iterative depth-first search)."""
    WHITE, GREY, BLACK = 0, 1, 2
    color = dict.fromkeys(graph, WHITE)
    for root in graph:
        if color.get(root, WHITE) != WHITE:
            continue
        stack = [(root, iter(graph.get(root, ())))]
        path = [root]
        color[root] = GREY
        while stack:
            node, it = stack[-1]
            nxt = next(it, None)
            if nxt is None:
                stack.pop()
                path.pop()
                color[node] = BLACK
                continue
            c = color.get(nxt, WHITE)
            if c == GREY:
                return path[path.index(nxt):] + [nxt]
            if c == WHITE:
                color[nxt] = GREY
                path.append(nxt)
                stack.append((nxt, iter(graph.get(nxt, ()))))
    return None


def algebraic_loop(components, connections, feedthrough) -> list[str] | None:
    """The variables of one direct-feedthrough cycle (["a.y", "b.u", "b.y", "a.u", "a.y"]) or None."""
    return find_cycle(variable_graph(components, connections, feedthrough))


def _topo(names: list[str], edges: set[tuple[str, str]]) -> list[str] | None:
    after = {n: set() for n in names}
    for a, b in edges:
        if a != b:
            after[b].add(a)
    out, done = [], set()
    while len(out) < len(names):
        ready = [n for n in names if n not in done and after[n] <= done]
        if not ready:
            return None
        out.append(ready[0])
        done.add(ready[0])
    return out


def derive_order(names: list[str], kinds: dict[str, str], connections, feedthrough) -> list[str]:
    """The Gauss-Seidel order (see the module docstring); the file order when the constraints contradict."""
    required, preferred = set(), set()
    for c in connections:
        if c.src == c.dst:
            continue
        if kinds[c.src] == "block":
            required.add((c.src, c.dst))
            continue
        ft = feedthrough.get(c.src, {}).get(c.src_var)
        if ft:  # the output reflects this grid point's inputs: read it after the source ran
            required.add((c.src, c.dst))
        elif kinds[c.dst] == "block":
            preferred.add((c.dst, c.src))
    for edges in (required | preferred, required):
        order = _topo(list(names), edges)
        if order is not None:
            return order
    return list(names)


__all__ = ["algebraic_loop", "derive_order", "find_cycle", "variable_graph"]
