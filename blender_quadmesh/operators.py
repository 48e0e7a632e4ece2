"""``object.quadmesh_fill`` and ``object.quadmesh_update``: read, mesh, write the results.

The operators are a ``try`` around bridge → core → bridge: every outline is read and meshed
before anything is written, so an error in any of them leaves the scene exactly as it was. A core
error is reported here (in Blender's words, ``bridge.error_message``) and nowhere else. A source
that has a result re-fills it in place; Update re-fills results with the options they store.

Large fills (estimated at 100k quads or more, when run from the UI) mesh in a worker thread
while a modal handler shows progress; Esc cancels through the core's progress callback, and
nothing is created. The worker never touches Blender data: reading and writing stay on the main
thread.
"""

import math
import threading
import time
from typing import NamedTuple

import bpy

from . import bridge, properties
from .core import OpenCurvesError, QuadMeshError, estimate_elements, quad_mesh, quick_estimate
from .core.quality import min_angles, quality

#: From this many estimated quads on, a fill started from the UI runs modal and can be cancelled.
MODAL_FROM = 100_000


class FillJob(NamedTuple):
    """One input, read and validated: its outline, its domain, the sizes in the outline's own
    units (None: the core's default), the options it is filled with (an operator, or a result's
    stored ones) and the result it goes into (None: a new object)."""

    ob: object
    outline: object
    domain: object
    size: float | None
    max_size: float | None
    options: object
    target: object


class FillError(Exception):
    """What to tell the user, in Blender's words; nothing has been changed."""


def result_of(ob):
    """The result filled from ``ob``: its ``<name>_quads`` if that is one, else the first by
    name (a duplicated result remembers the same source), or None."""
    found = sorted(
        (o for o in bpy.data.objects if o.type == "MESH" and o.quadmesh.source == ob),
        key=lambda o: (o.name != f"{ob.name}_quads", o.name),
    )
    return found[0] if found else None


def read_job(ob, options, depsgraph, target) -> FillJob:
    """``ob`` read and validated for a fill with ``options``; raises ``FillError``."""
    if 0 < options.per_turn < 3:
        raise FillError("Edges per Turn must be 0 (off) or at least 3")
    if options.max_size > 0 and 0 < options.max_size < options.size:
        raise FillError("Max Element Size must be at least the Element Size")
    try:
        outline = bridge.read_outline(ob, depsgraph)
        domain = outline.domain.validated(options.fill)
    except OpenCurvesError as exc:
        raise FillError(bridge.open_outline_message(ob, exc.curves)) from exc
    except QuadMeshError as exc:
        raise FillError(f"{ob.name}: {exc}") from exc
    size, max_size = outline_sizes(options, outline)
    return FillJob(ob, outline, domain, size, max_size, properties.options_of(options), target)


def outline_sizes(options, outline) -> tuple:
    """``(size, max_size)`` of ``options`` (world lengths, 0 meaning the default) in the
    outline's own units, None for the core's default."""
    size = options.size / outline.scale if options.size > 0 else None
    max_size = options.max_size / outline.scale if options.max_size > 0 else None
    return size, max_size


def estimated(job: FillJob) -> float:
    return estimate_elements(job.domain, job.size, job.max_size)


#: The sidebar estimates at most this many selected objects (it reads them on every redraw).
ESTIMATE_AT_MOST = 16


def selection_estimate(context, options) -> str:
    """The sidebar's line: about how many quads filling the selection with ``options`` makes
    (``core.quick_estimate``: no validation, before any refinement), or "" when there is
    nothing to estimate. Never raises: a panel that fails to draw shows nothing at all."""
    inputs = fill_inputs(context.selected_objects)
    if not inputs or len(inputs) > ESTIMATE_AT_MOST:
        return ""
    total = 0.0
    try:
        depsgraph = context.evaluated_depsgraph_get()
        for ob in inputs:
            outline = bridge.read_outline(ob, depsgraph)
            total += quick_estimate(outline.domain, *outline_sizes(options, outline))
    except Exception:  # noqa: BLE001 - an outline the fill would refuse: it says why then
        return ""
    return f"About {total:,.0f} quads"


def mesh_jobs(jobs, progress=None) -> list:
    """``(job, mesh)`` for every job; raises the first core error (tagged with the object's
    name)."""
    results = []
    for k, job in enumerate(jobs):

        def report(stage, fraction, k=k):
            return progress is None or progress((k + fraction) / len(jobs))

        o = job.options
        try:
            mesh = quad_mesh(
                job.domain,
                job.size,
                repel=o.repel,
                quality=o.quality,
                grading=o.grading,
                max_size=job.max_size,
                size_from_curvature=o.per_turn or None,
                sharp_angle=math.degrees(o.sharp_angle),
                max_elements=o.max_elements,
                progress=report,
            )
        except QuadMeshError as exc:
            raise MeshingError(job, exc) from exc
        results.append((job, mesh))
    return results


class MeshingError(QuadMeshError):
    """The core refused a job: ``described()`` says why in Blender's words (on the main thread:
    it reads the object's transform and the scene's units)."""

    def __init__(self, job: FillJob, cause: QuadMeshError):
        super().__init__(f"{job.ob.name}: {cause}")
        self.job, self.cause = job, cause

    def described(self) -> str:
        return bridge.error_message(self.job.ob, self.job.outline, self.cause)


def described(exc: Exception) -> str:
    """What to report for an error of a fill."""
    return exc.described() if isinstance(exc, MeshingError) else str(exc)


def write_results(results) -> list:
    """Each mesh into its job's result (emptied and re-filled in place), or a new object beside
    its source; each result remembers its source and options. Returns the results."""
    written = []
    for job, mesh in results:
        region_materials = job.options.region_materials
        if job.target is not None:
            bridge.replace_mesh(job.target, job.outline, mesh, region_materials)
            result = job.target
        else:
            result = bridge.write_mesh(job.ob, job.outline, mesh, region_materials)
        properties.copy_options(job.options, result.quadmesh)
        result.quadmesh.source, result.quadmesh.source_name = job.ob, job.ob.name
        written.append(result)
    return written


def record(context, results, seconds: float) -> str:
    """The fill's figures into the sidebar's settings; the message to report."""
    total = sum(m.n_quads for _, m in results)
    settings = context.scene.quadmesh
    settings.last_elements = total
    settings.last_theta_min = math.radians(min(float(min_angles(m).min()) for _, m in results))
    settings.last_theta_max = math.radians(max(quality(m)["theta_max"] for _, m in results))
    settings.last_seconds = seconds
    return (
        f"QuadMesh: {total:,} quads in {len(results)} object(s), angles "
        f"{math.degrees(settings.last_theta_min):.1f}°–"
        f"{math.degrees(settings.last_theta_max):.1f}°"
    )


class OBJECT_OT_quadmesh_fill(properties.FillOptions, bpy.types.Operator):
    """Fill the selected curves, text and edge-loop meshes with all-quad meshes (a source that
    has a result already re-fills it in place)"""

    bl_idname = "object.quadmesh_fill"
    bl_label = "Quad Mesh Fill"
    bl_options = {"REGISTER", "UNDO"}

    @classmethod
    def poll(cls, context):
        return context.mode == "OBJECT"

    # -- the three steps --------------------------------------------------------------------
    def _read(self, context):
        """A ``FillJob`` for every selected input, or None after a report."""
        inputs = fill_inputs(context.selected_objects)
        if not inputs:
            self.report(
                {"ERROR"}, "Select curve, text, Grease Pencil or edge-loop mesh objects to fill"
            )
            return None
        depsgraph = context.evaluated_depsgraph_get()
        try:
            return [read_job(ob, self, depsgraph, result_of(ob)) for ob in inputs]
        except FillError as exc:
            self.report({"ERROR"}, str(exc))
            return None

    def _mesh(self, jobs, progress=None):
        return mesh_jobs(jobs, progress)

    def _write(self, context, results, seconds):
        for ob in context.selected_objects:
            ob.select_set(False)
        written = write_results(results)
        context.view_layer.objects.active = written[-1]
        for ob in written:
            ob.select_set(True)
        self.report({"INFO"}, record(context, results, seconds))
        return {"FINISHED"}

    # -- entry points -----------------------------------------------------------------------
    def execute(self, context):
        start = time.perf_counter()
        jobs = self._read(context)
        if jobs is None:
            return {"CANCELLED"}
        wm = context.window_manager
        wm.progress_begin(0, 100)
        try:
            results = self._mesh(jobs, lambda f: wm.progress_update(int(100 * f)) or True)
        except QuadMeshError as exc:
            self.report({"ERROR"}, described(exc))
            return {"CANCELLED"}
        finally:
            wm.progress_end()
        return self._write(context, results, time.perf_counter() - start)

    def invoke(self, context, event):
        if bpy.app.background or context.window is None:
            return self.execute(context)
        jobs = self._read(context)
        if jobs is None:
            return {"CANCELLED"}
        estimate = sum(estimated(j) for j in jobs)
        if estimate < MODAL_FROM:
            return self.execute(context)
        self._jobs, self._start = jobs, time.perf_counter()
        self._cancel, self._fraction = threading.Event(), 0.0
        self._results, self._error = None, None
        self._thread = threading.Thread(target=self._work, daemon=True)
        self._thread.start()
        wm = context.window_manager
        wm.progress_begin(0, 100)
        self._timer = wm.event_timer_add(0.1, window=context.window)
        wm.modal_handler_add(self)
        self.report({"INFO"}, f"QuadMesh: about {estimate:,.0f} quads; Esc cancels")
        return {"RUNNING_MODAL"}

    def _work(self):
        def progress(fraction):
            self._fraction = fraction
            return not self._cancel.is_set()

        try:
            self._results = self._mesh(self._jobs, progress)
        except QuadMeshError as exc:
            self._error = exc

    def modal(self, context, event):
        if event.type == "ESC":
            self._cancel.set()
        if event.type != "TIMER":
            return {"RUNNING_MODAL"} if event.type == "ESC" else {"PASS_THROUGH"}
        wm = context.window_manager
        wm.progress_update(int(100 * self._fraction))
        if self._thread.is_alive():
            return {"RUNNING_MODAL"}
        wm.event_timer_remove(self._timer)
        wm.progress_end()
        if self._cancel.is_set():
            self.report({"INFO"}, "QuadMesh: cancelled; nothing was created")
            return {"CANCELLED"}
        if self._error is not None:
            self.report({"ERROR"}, described(self._error))
            return {"CANCELLED"}
        return self._write(context, self._results, time.perf_counter() - self._start)


def fill_inputs(selected) -> list:
    """The objects to fill: the selected curves, text and meshes, where a selected result
    stands for its source (filling it again re-fills it with the new options), each once."""
    out = []
    for ob in selected:
        source = ob.quadmesh.source if ob.type == "MESH" else None
        if source is not None:
            ob = source
        if ob.type in bridge.SUPPORTED and ob not in out:
            out.append(ob)
    return out


class OBJECT_OT_quadmesh_update(bpy.types.Operator):
    """Re-fill the selected QuadMesh results (or the results of the selected sources) in place,
    with the options each was filled with"""

    bl_idname = "object.quadmesh_update"
    bl_label = "Quad Mesh Update"
    bl_options = {"REGISTER", "UNDO"}

    @classmethod
    def poll(cls, context):
        return context.mode == "OBJECT"

    def execute(self, context):
        start = time.perf_counter()
        targets = selected_results(context.selected_objects)
        if not targets:
            self.report({"ERROR"}, "Select QuadMesh results, or the objects they were filled from")
            return {"CANCELLED"}
        try:
            jobs = [refill_job(t, context.evaluated_depsgraph_get()) for t in targets]
            results = mesh_jobs(jobs)
        except (FillError, QuadMeshError) as exc:
            self.report({"ERROR"}, described(exc))
            return {"CANCELLED"}
        write_results(results)
        self.report({"INFO"}, record(context, results, time.perf_counter() - start))
        return {"FINISHED"}


def selected_results(selected) -> list:
    """The results among ``selected`` and those of the selected sources, each once."""
    out = [ob for ob in selected if is_result(ob)]
    for ob in selected:
        result = result_of(ob)
        if result is not None and result not in out:
            out.append(result)
    return out


def is_result(ob) -> bool:
    return ob.type == "MESH" and bool(ob.quadmesh.source_name)


def refill_job(result, depsgraph) -> FillJob:
    """The job that re-fills ``result`` from its source with its stored options."""
    source = result.quadmesh.source
    if source is None:
        raise FillError(
            f"{result.name}: {result.quadmesh.source_name!r}, the object it was filled from, "
            "no longer exists"
        )
    return read_job(source, result.quadmesh, depsgraph, result)
