"""Live results: a result with "Live" on is re-filled when its source's geometry changes.

A depsgraph handler notes which live results' sources changed (``QuadMeshResult.live_pending``
on the result: no state is kept in this module) and starts a timer; the timer re-fills them
once the edits pause for ``DEBOUNCE`` seconds, so dragging a control point re-fills once, not on
every step. Nothing happens during playback or a render, and a fill estimated above
``LIVE_LIMIT`` quads is not made live: the result says so in its status (shown in the sidebar)
and waits for an explicit update. A live fill that fails leaves the result as it was and says
why in the same status; it never raises into Blender's handler loop.
"""

import bpy

from .core import QuadMeshError
from .operators import FillError, described, estimated, mesh_jobs, refill_job, write_results

#: Seconds the edits must pause before a live re-fill.
DEBOUNCE = 0.3

#: Above this estimated quad count a live result waits for "Update" (a re-fill that takes
#: seconds on every edit would make editing the source unusable).
LIVE_LIMIT = 50_000


def _busy() -> bool:
    """Playback or a render is running: no live work."""
    playing = any(s.is_animation_playing for s in bpy.data.screens)
    return playing or bpy.app.is_job_running("RENDER")


def live_results():
    return [o for o in bpy.data.objects if o.type == "MESH" and o.quadmesh.live]


@bpy.app.handlers.persistent
def on_depsgraph_update(scene, depsgraph) -> None:
    """Mark the live results whose source's geometry changed, and start the timer."""
    changed = {
        u.id.original.name
        for u in depsgraph.updates
        if isinstance(u.id, bpy.types.Object) and u.is_updated_geometry
    }
    if not changed or _busy():
        return
    marked = False
    for result in live_results():
        source = result.quadmesh.source
        if source is not None and source.name in changed and not result.quadmesh.live_pending:
            result.quadmesh.live_pending = True
            marked = True
    if marked and not bpy.app.timers.is_registered(refill_pending):
        bpy.app.timers.register(refill_pending, first_interval=DEBOUNCE)


def refill_pending() -> float | None:
    """Re-fill every live result marked as changed (the timer's callback: ``DEBOUNCE`` runs it
    again after playback or a render, None ends it)."""
    if _busy():
        return DEBOUNCE  # try again after playback or the render
    depsgraph = bpy.context.evaluated_depsgraph_get()
    for result in live_results():
        if not result.quadmesh.live_pending:
            continue
        result.quadmesh.live_pending = False
        result.quadmesh.live_status = refill_live(result, depsgraph)
    return None


def refill_now() -> None:
    """Re-fill now what waits for the timer, and cancel the timer (a headless session, which
    runs no timers, calls this; a timer left registered keeps bpy 4.5 from exiting)."""
    if bpy.app.timers.is_registered(refill_pending):
        bpy.app.timers.unregister(refill_pending)
    refill_pending()


def refill_live(result, depsgraph) -> str:
    """Re-fill one live result; the status to show (empty when it worked)."""
    try:
        job = refill_job(result, depsgraph)
        estimate = estimated(job)
        if estimate > LIVE_LIMIT:
            return (
                f"Live paused: about {estimate:,.0f} quads (over {LIVE_LIMIT:,}); "
                "press Update to re-fill"
            )
        write_results(mesh_jobs([job]))
    except (FillError, QuadMeshError) as exc:
        return f"Live: {described(exc)}"
    return ""


def register() -> None:
    if on_depsgraph_update not in bpy.app.handlers.depsgraph_update_post:
        bpy.app.handlers.depsgraph_update_post.append(on_depsgraph_update)


def unregister() -> None:
    if on_depsgraph_update in bpy.app.handlers.depsgraph_update_post:
        bpy.app.handlers.depsgraph_update_post.remove(on_depsgraph_update)
    if bpy.app.timers.is_registered(refill_pending):
        bpy.app.timers.unregister(refill_pending)
