"""Small dense and graph algorithms of the load-time analysis, in numpy and plain Python (the
matrices and graphs are a robot's, tens of rows), so that loading a robot imports no scipy,
whose import costs more than the analysis itself."""

from __future__ import annotations

import numpy as np


def pivoted_columns(matrix: np.ndarray) -> np.ndarray:
    """The column order of a QR factorisation with column pivoting (Businger and Golub, as
    LAPACK's ``dgeqp3``): at each step the column of largest norm orthogonal to those before."""
    work = np.array(matrix, dtype=float)
    rows, columns = work.shape
    order = np.arange(columns)
    for k in range(min(rows, columns)):
        rest = work[k:, k:]
        p = k + int(np.argmax(np.einsum("ij,ij->j", rest, rest)))
        work[:, [k, p]], order[[k, p]] = work[:, [p, k]], order[[p, k]]
        x = work[k:, k]
        size = float(np.linalg.norm(x))
        if size == 0.0:
            break  # the rest is zero
        reflector = x.copy()
        reflector[0] += np.copysign(size, x[0])
        work[k:, k:] -= np.outer(reflector, 2.0 * (reflector @ work[k:, k:]) / (reflector @ reflector))
    return order


def null_space(matrix: np.ndarray, rcond: float | None = None) -> np.ndarray:
    """An orthonormal basis of the null space (columns), by SVD: the right singular vectors of
    singular values at most ``rcond`` (default: machine epsilon times the larger dimension)
    times the largest."""
    rows, columns = matrix.shape
    _, singular, vh = np.linalg.svd(matrix, full_matrices=True)
    relative = np.finfo(float).eps * max(rows, columns) if rcond is None else rcond
    tolerance = (singular.max() if singular.size else 0.0) * relative
    return vh[int(np.sum(singular > tolerance)):].T.copy()


def maximum_matching(pattern: np.ndarray) -> np.ndarray:
    """For each row of a boolean (R, C) pattern, its column in a maximum matching (-1 if none): a
    greedy matching (each row its first free column), completed by augmenting paths."""
    rows, columns = pattern.shape
    row_of = np.full(columns, -1)
    neighbours = [np.flatnonzero(pattern[r]) for r in range(rows)]

    def augment(row: int, seen: np.ndarray) -> bool:
        for column in neighbours[row]:
            if not seen[column]:
                seen[column] = True
                if row_of[column] < 0 or augment(int(row_of[column]), seen):
                    row_of[column] = row
                    return True
        return False

    for row in range(rows):  # greedy: the first free column of each row
        free = [column for column in neighbours[row] if row_of[column] < 0]
        if free:
            row_of[free[0]] = row
    for row in sorted(set(range(rows)) - set(row_of[row_of >= 0].tolist())):  # then augmenting paths
        augment(row, np.zeros(columns, dtype=bool))
    column_of = np.full(rows, -1)
    matched = np.flatnonzero(row_of >= 0)
    column_of[row_of[matched]] = matched
    return column_of


def strong_components(graph: np.ndarray) -> list[np.ndarray]:
    """The strongly connected components of a directed graph (edge i -> j where ``graph[i, j]``),
    by Tarjan's algorithm; each component's nodes sorted, the components by their first node."""
    count = graph.shape[0]
    successors = [np.flatnonzero(graph[i]) for i in range(count)]
    index, low = np.full(count, -1), np.zeros(count, dtype=int)
    on_stack = np.zeros(count, dtype=bool)
    stack: list[int] = []
    components: list[np.ndarray] = []
    counter = 0

    def visit(node: int) -> None:
        nonlocal counter
        index[node] = low[node] = counter
        counter += 1
        stack.append(node)
        on_stack[node] = True
        for successor in successors[node]:
            if index[successor] < 0:
                visit(int(successor))
                low[node] = min(low[node], low[successor])
            elif on_stack[successor]:
                low[node] = min(low[node], index[successor])
        if low[node] == index[node]:
            members = []
            while True:
                member = stack.pop()
                on_stack[member] = False
                members.append(member)
                if member == node:
                    break
            components.append(np.sort(members))

    for node in range(count):
        if index[node] < 0:
            visit(node)
    return sorted(components, key=lambda members: int(members[0]))
