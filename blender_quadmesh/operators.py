"""``bpy.ops.object.quadmesh_fill``: read the selected outlines, mesh each, write the results.

The operator is a ``try`` around bridge → core → bridge: every outline is read and meshed before
anything is written, so an error in any of them leaves the scene exactly as it was. A core error
is reported here and nowhere else.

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
from .core import OpenCurvesError, QuadMeshError, estimate_elements, quad_mesh
from .core.quality import min_angles, quality

#: From this many estimated quads on, a fill started from the UI runs modal and can be cancelled.
MODAL_FROM = 100_000


class FillJob(NamedTuple):
    """One selected input, read and validated: its outline, its domain, and the sizes in the
    outline's own units (None: the core's default)."""

    ob: object
    outline: object
    domain: object
    size: float | None
    max_size: float | None


class OBJECT_OT_quadmesh_fill(bpy.types.Operator):
    """Fill the selected curves, text and edge-loop meshes with all-quad meshes"""

    bl_idname = "object.quadmesh_fill"
    bl_label = "Quad Mesh Fill"
    bl_options = {"REGISTER", "UNDO"}

    size: properties.size_property()
    max_size: properties.max_size_property()
    per_turn: properties.per_turn_property()
    repel: properties.repel_property()
    fill: properties.fill_property()
    quality: properties.quality_property()
    sharp_angle: properties.sharp_angle_property()
    grading: properties.grading_property()
    max_elements: properties.max_elements_property()
    region_materials: properties.materials_property()

    @classmethod
    def poll(cls, context):
        return context.mode == "OBJECT"

    # -- the three steps --------------------------------------------------------------------
    def _read(self, context):
        """A ``FillJob`` for every selected input, or None after a report."""
        inputs = [ob for ob in context.selected_objects if ob.type in bridge.SUPPORTED]
        if not inputs:
            self.report({"ERROR"}, "Select curve, text or edge-loop mesh objects to fill")
            return None
        if 0 < self.per_turn < 3:
            self.report({"ERROR"}, "Edges per Turn must be 0 (off) or at least 3")
            return None
        depsgraph = context.evaluated_depsgraph_get()
        jobs = []
        for ob in inputs:
            try:
                outline = bridge.read_outline(ob, depsgraph)
                domain = outline.domain.validated(self.fill)
            except OpenCurvesError as exc:
                self.report({"ERROR"}, bridge.open_outline_message(ob, exc.curves))
                return None
            except QuadMeshError as exc:
                self.report({"ERROR"}, f"{ob.name}: {exc}")
                return None
            size = self.size / outline.scale if self.size > 0 else None
            if self.max_size > 0 and 0 < self.max_size < self.size:
                self.report({"ERROR"}, "Max Element Size must be at least the Element Size")
                return None
            max_size = self.max_size / outline.scale if self.max_size > 0 else None
            jobs.append(FillJob(ob, outline, domain, size, max_size))
        return jobs

    def _mesh(self, jobs, progress=None):
        """Mesh every job; raises the first core error (tagged with the object's name)."""
        results = []
        for k, (ob, outline, domain, size, max_size) in enumerate(jobs):

            def report(stage, fraction, k=k):
                return progress is None or progress((k + fraction) / len(jobs))

            try:
                mesh = quad_mesh(
                    domain,
                    size,
                    repel=self.repel,
                    quality=self.quality,
                    grading=self.grading,
                    max_size=max_size,
                    size_from_curvature=self.per_turn or None,
                    sharp_angle=math.degrees(self.sharp_angle),
                    max_elements=self.max_elements,
                    progress=report,
                )
            except QuadMeshError as exc:
                raise QuadMeshError(f"{ob.name}: {exc}") from exc
            results.append((ob, outline, mesh))
        return results

    def _write(self, context, results, seconds):
        for ob in context.selected_objects:
            ob.select_set(False)
        created = [bridge.write_mesh(ob, o, m, self.region_materials) for ob, o, m in results]
        context.view_layer.objects.active = created[-1]
        for new in created:
            new.select_set(True)
        total = sum(m.n_quads for _, _, m in results)
        q = [quality(m) for _, _, m in results]
        settings = context.scene.quadmesh
        settings.last_elements = total
        settings.last_theta_min = math.radians(
            min(float(min_angles(m).min()) for _, _, m in results)
        )
        settings.last_theta_max = math.radians(max(r["theta_max"] for r in q))
        settings.last_seconds = seconds
        self.report(
            {"INFO"},
            f"QuadMesh: {total:,} quads in {len(created)} object(s), angles "
            f"{math.degrees(settings.last_theta_min):.1f}°–"
            f"{math.degrees(settings.last_theta_max):.1f}°",
        )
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
            self.report({"ERROR"}, str(exc))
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
        estimate = sum(estimate_elements(j.domain, j.size, j.max_size) for j in jobs)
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
            self.report({"ERROR"}, str(self._error))
            return {"CANCELLED"}
        return self._write(context, self._results, time.perf_counter() - self._start)
