"""OpenCL backend: the growth step of ``kernels/grow.cl`` on any OpenCL device.

Runs on a GPU driver where one exists and on pocl (CPU) elsewhere. The state stays on the
device for the whole growth; the host reads three flags only every ``check_every`` steps.
"""

from __future__ import annotations

import logging
import time
from importlib import resources

import numpy as np

from ..errors import BackendError, GrowthStalled
from ..opencl import import_cl, pick_device
from .problem import GrowthProblem
from .state import FieldState, Pins
from .stepping import GrowthRun, ProgressFn

log = logging.getLogger("tessera")


class OpenCLBackend:
    """Growth on an OpenCL device (float32 by default; double where asked and supported)."""

    name = "opencl"

    def __init__(self, double: bool = False) -> None:
        cl = import_cl()
        self._cl = cl
        dev = pick_device(cl)
        self.ctx = cl.Context([dev])
        self.queue = cl.CommandQueue(self.ctx)
        self.dtype = np.float64 if double else np.float32
        self.device = f"{dev.name.strip()} ({dev.platform.name.strip()})"
        per_unit = 4 if dev.type & cl.device_type.CPU else 32
        self._work_items = 64 * max(int(dev.max_compute_units), 1) * per_unit
        src = resources.files("core.fields").joinpath("kernels/grow.cl").read_text()
        self._src = src
        self._programs: dict[int, object] = {}
        self._problem: GrowthProblem | None = None
        self._bufs: dict[str, object] = {}
        log.info("OpenCL backend on %s", self.device)

    def _kernel(self, slots: int):
        """The program for ``slots`` slots per vertex, built once."""
        if slots not in self._programs:
            real = "double" if self.dtype == np.float64 else "float"
            opts = [f"-DK={slots}", f"-DREAL={real}"]
            try:
                prog = self._cl.Program(self.ctx, self._src).build(options=opts)
            except Exception as exc:  # noqa: BLE001
                raise BackendError(f"OpenCL kernel build failed on {self.device}: {exc}") from exc
            self._programs[slots] = prog
        return self._programs[slots]

    def _upload_problem(self, problem: GrowthProblem) -> None:
        if self._problem is problem:
            return
        cl, mf = self._cl, self._cl.mem_flags
        W = problem.weights
        arrays = {
            "indptr": W.indptr.astype(np.int32),
            "indices": W.indices.astype(np.int32),
            "weights": W.data.astype(self.dtype),
            "degree": problem.degree.astype(self.dtype),
            "stiff_degree": problem.implicit_degree.astype(self.dtype),
            "mass": problem.mass.astype(self.dtype),
        }
        self._bufs = {k: cl.Buffer(self.ctx, mf.READ_ONLY | mf.COPY_HOST_PTR, hostbuf=a) for k, a in arrays.items()}
        self._problem = problem

    def to_native(self, state: FieldState) -> FieldState:
        return state.astype(self.dtype)

    def grow(
        self,
        problem: GrowthProblem,
        state: FieldState,
        pins: Pins,
        movable: np.ndarray | None = None,
        progress: ProgressFn | None = None,
        frozen_cells: np.ndarray | None = None,
        fixed_steps: int | None = None,
    ) -> GrowthRun:
        cl, mf = self._cl, self._cl.mem_flags
        p = problem.params
        n, K = state.ids.shape
        program = self._kernel(K)
        self._upload_problem(problem)
        st = self.to_native(state)
        st.pin(pins)
        pinned = np.full(n, -1, dtype=np.int32)
        pinned[pins.vertices] = pins.cells
        mov = np.ones(n, dtype=np.uint8) if movable is None else movable.astype(np.uint8)
        n_cells = max(pins.n_cells, int(st.ids.max()) + 1, 1)
        frozen = np.zeros(n_cells, dtype=np.uint8)
        if frozen_cells is not None:
            frozen[: len(frozen_cells)] = np.asarray(frozen_cells, dtype=np.uint8)[:n_cells]

        def buf(a):
            return cl.Buffer(self.ctx, mf.READ_WRITE | mf.COPY_HOST_PTR, hostbuf=np.ascontiguousarray(a))

        ids, vals, base = buf(st.ids), buf(st.vals), buf(st.base)
        scratch = (buf(st.ids), buf(st.vals), buf(st.base))
        changed = buf(np.zeros(n, dtype=np.uint8))
        pin_buf, mov_buf, frozen_buf = buf(pinned), buf(mov), buf(frozen)
        stamp = buf(np.full(n, -1, dtype=np.int32))
        first = np.arange(n, dtype=np.int32) if movable is None else np.flatnonzero(movable).astype(np.int32)
        lists = [buf(np.r_[first, np.zeros(n - len(first), np.int32)]), buf(np.zeros(n, dtype=np.int32))]
        counts = np.array([len(first), 0, 0], dtype=np.int32)
        count_buf = buf(counts)
        work_items = min(((n + 63) // 64) * 64, self._work_items)
        flags = np.zeros(5, dtype=np.int32)
        any_frozen = bool(frozen.any())
        flags_buf = buf(flags)
        real = self.dtype
        b = self._bufs
        scalars = [real(problem.dt), real(p.mu), real(p.penalty), real(0.5 * p.gradient**2), real(p.contact),
                   real(p.drop_below), real(p.change_tol), real(p.base_tol), real(p.stall_base), real(p.stall_change)]
        t0 = time.perf_counter()
        steps, cur, converged = 0, 0, False
        if len(first) == 0:
            converged = True
        limit = p.max_steps if fixed_steps is None else fixed_steps
        # the two kernels for each parity of the step, their arguments set once
        launches = []
        for c in (0, 1):
            g = cl.Kernel(program, "grow_step")
            g.set_args(count_buf, np.int32(c), lists[c], b["indptr"], b["indices"], b["weights"], b["degree"],
                       b["stiff_degree"], b["mass"], ids, vals, base, *scratch, changed, pin_buf, mov_buf, frozen_buf,
                       *scalars, flags_buf)
            k = cl.Kernel(program, "commit")
            k.set_args(count_buf, np.int32(c), lists[c], b["indptr"], b["indices"], *scratch, changed, ids, vals,
                       base, stamp, lists[1 - c])
            launches.append((g, k))
        while not converged and steps < limit:
            check = (steps + 1) % p.check_every == 0
            if check:
                cl.enqueue_fill_buffer(self.queue, flags_buf, np.int32(0), 0, flags.nbytes)
            g, k = launches[cur]
            cl.enqueue_nd_range_kernel(self.queue, g, (work_items,), (64,))
            cl.enqueue_nd_range_kernel(self.queue, k, (work_items,), (64,))
            cur = 1 - cur
            steps += 1
            if check:
                cl.enqueue_copy(self.queue, flags, flags_buf)
                cl.enqueue_copy(self.queue, counts, count_buf)
                if progress is not None:
                    progress(steps, int(counts[cur]), float(flags[2]))
                settled = (flags[4] == 0 and flags[3] == 0) if any_frozen else (flags[1] == 0 and flags[2] == 0)
                if counts[cur] == 0 or flags[0] == 0 or settled:
                    converged = True
        self.queue.finish()
        seconds = time.perf_counter() - t0
        if not converged and fixed_steps is None:
            raise GrowthStalled(
                f"field growth did not converge in {p.max_steps} steps; the mesh may have regions no "
                "seed can reach (add seeds there) or very uneven triangles (remesh it)"
            )
        cl.enqueue_copy(self.queue, st.ids, ids)
        cl.enqueue_copy(self.queue, st.vals, vals)
        cl.enqueue_copy(self.queue, st.base, base)
        self.queue.finish()
        return GrowthRun(st, steps, seconds, converged)
