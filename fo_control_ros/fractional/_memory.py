"""History storage behind the streaming operators.

Every operator is a convolution over "items" (an interval's data, or a sample): the newest item
has lag 0. value = sum_lag sum_p W[lag, p] item[lag, p]. Three memories implement that sum:
  ExactMemory  all items, O(n) per step (weights tabulated once, or recomputed per step for a
               variable order),
  ShortMemory  the last `keep` items only (ring buffer, O(keep) per step),
  SOEMemory    the newest n_local items exactly, older ones through a sum of exponentials:
               W[lag, p] ~ sum_i C[i, p] rho_i^(lag - n_local), history H (N, m) updated by
               H <- rho H + C item_leaving_local_window; O(N) per step for any n.
advance() is idempotent and moves the item that leaves the local window into the history;
value(item) never changes state; commit(item) stores it.
"""
import numpy as np


def _dot_time(buf, w):
    """sum_k buf[:, k] w[k] for each row: einsum over the contiguous time axis.

    (Not BLAS gemv: a multithreaded gemv stalls for milliseconds on an oversubscribed machine.)
    """
    return np.einsum('ij,j->i', buf, w)


class ExactMemory:
    def __init__(self, p, m, weights, variable=False):
        self.p, self.m = p, m
        # weights(lags) -> (len, p); or weights(lags, step) if variable
        self.weights = weights
        self.variable = variable
        self.reset()

    def reset(self):
        self.count = 0
        self.buf = np.zeros((self.p, self.m, 64))             # time along the last axis
        self._set_table(None if self.variable else self.weights(np.arange(65)))

    def _set_table(self, table):
        self.table = table
        # reversed copies per data vector: lags c..1 are rev[L-1-c : L-1], contiguous
        self.rev = None if table is None else [np.ascontiguousarray(table[::-1, q])
                                               for q in range(self.p)]

    def advance(self, step=None):
        if self.variable:
            self._set_table(self.weights(np.arange(self.count + 1), step))
        elif self.table.shape[0] < self.count + 1:
            size = max(2 * self.table.shape[0], 1 << int(np.ceil(np.log2(self.count + 1))))
            self._set_table(self.weights(np.arange(size)))

    def value(self, item):
        c = self.count
        out = self.table[0] @ item
        if c:
            L = self.table.shape[0]
            for q in range(self.p):
                out = out + _dot_time(self.buf[q, :, :c], self.rev[q][L - 1 - c:L - 1])
        return out

    def commit(self, item):
        if self.count == self.buf.shape[2]:
            self.buf = np.concatenate((self.buf, np.zeros_like(self.buf)), axis=2)
        self.buf[:, :, self.count] = item
        self.count += 1


class ShortMemory:
    def __init__(self, p, m, weights, keep, variable=False):
        self.p, self.m, self.keep = p, m, int(keep)
        self.weights = weights
        self.variable = variable
        self.reset()

    def reset(self):
        self.count = 0
        self.buf = np.zeros((self.p, self.m, 2 * self.keep))   # doubled ring: contiguous window
        self._set_table(None if self.variable else self.weights(np.arange(self.keep + 1)))

    def _set_table(self, table):
        self.table = table
        # lags keep..1 for the window oldest..newest
        self.rev = None if table is None else [np.ascontiguousarray(table[self.keep:0:-1, q])
                                               for q in range(self.p)]

    def advance(self, step=None):
        if self.variable:
            self._set_table(self.weights(np.arange(self.keep + 1), step))

    def value(self, item):
        q0 = self.count % self.keep
        out = self.table[0] @ item
        for q in range(self.p):
            out = out + _dot_time(self.buf[q, :, q0:q0 + self.keep], self.rev[q])
        return out

    def commit(self, item):
        q0 = self.count % self.keep
        self.buf[:, :, q0] = item
        self.buf[:, :, q0 + self.keep] = item
        self.count += 1


class SOEMemory:
    def __init__(self, p, m, w_local, rho, coef):
        self.p, self.m = p, m
        self.w_local = np.asarray(w_local, dtype=float)        # (n_local, p) exact weights
        self.n_local = self.w_local.shape[0]
        self.rho = np.asarray(rho, dtype=float)[:, None]       # (N, 1)
        self.coef = np.asarray(coef, dtype=float)              # (N, p)
        self.n_exp = self.rho.shape[0]
        self.reset()

    def reset(self):
        self.count = 0
        self.H = np.zeros((self.n_exp, self.m))
        self._tmp = np.empty((self.n_exp, self.m))
        self._ones = np.ones(self.n_exp)
        # full-array multiply beats broadcasting
        self._rho_full = np.repeat(self.rho, self.m, axis=1)
        # newest committed items, oldest first
        self.recent = []
        self.pending = None

    def advance(self, step=None):
        if self.pending is not None:
            H = self.H
            np.matmul(self.coef, self.pending, out=self._tmp)
            H *= self._rho_full
            H += self._tmp
            self.pending = None
            if self.count % 512 == 0:
                # fast modes of a long-zero input would decay into denormals, which are slow
                H[np.abs(H) < 1e-250] = 0.0

    def value(self, item):
        out = self.w_local[0] @ item
        for lag, old in enumerate(reversed(self.recent), start=1):
            out = out + self.w_local[lag] @ old
        if self.n_exp:
            out = out + self._ones @ self.H
        return out

    def commit(self, item):
        self.recent.append(item)
        if len(self.recent) >= self.n_local:
            self.pending = self.recent.pop(0)
        self.count += 1

    def step(self, item):
        """advance + value + commit in one call (the hot path of a streaming operator)."""
        H = self.H
        if self.pending is not None:
            np.matmul(self.coef, self.pending, out=self._tmp)
            H *= self._rho_full
            H += self._tmp
            if self.count % 512 == 0:
                H[np.abs(H) < 1e-250] = 0.0
        w = self.w_local
        out = self._ones @ H
        out += w[0] @ item
        if self.n_local == 1:
            self.pending = item
        else:
            recent = self.recent
            for lag, old in enumerate(reversed(recent), start=1):
                out += w[lag] @ old
            recent.append(item)
            self.pending = recent.pop(0) if len(recent) >= self.n_local else None
        self.count += 1
        return out
