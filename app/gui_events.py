"""The window's events: camera interaction, clicks, keys, timers, resizing.

A camera change in view (a) traces again: while the camera is dragged, a low-resolution pass
at most every :data:`app.gui.DRAG_INTERVAL` seconds; when the interaction ends, the low pass
at once and the full pass from a one-shot timer, so that the window shows the low pass and
takes events in between (off-screen, with no event loop, both passes run at once). A click
(press and release within two pixels) picks a box in view (a) or a pixel in (b) or (c).

Traps handled here: the interactor style grabs the interactor's focus on a button press, so
the press and release observers are *passive* (they would not hear the release otherwise);
and every handler reports its exceptions in the window instead of raising into VTK.
"""

from __future__ import annotations

import time

#: A press and a release at most this many pixels apart are a click.
CLICK_SLOP = 2
#: Milliseconds between the low-resolution pass and the full pass of a live window.
FULL_PASS_DELAY_MS = 15


class WindowEvents:
    """Observers of one app's interactor and render window."""

    def __init__(self, app):
        self.app = app
        self.interacting = False
        self._last_drag = 0.0
        self._press = None
        self._pending = None       # (timer id, function) of the deferred full pass
        iren = app.plotter.iren.interactor
        style = iren.GetInteractorStyle()
        style.AddObserver("StartInteractionEvent", self._on_start)
        style.AddObserver("InteractionEvent", self._on_drag)
        style.AddObserver("EndInteractionEvent", self._on_end)
        for event, handler in (("LeftButtonPressEvent", self._on_press),
                               ("LeftButtonReleaseEvent", self._on_release)):
            iren.GetCommand(iren.AddObserver(event, handler, 1.0)).SetPassiveObserver(1)
        iren.AddObserver("TimerEvent", self._on_timer)
        iren.AddObserver("KeyReleaseEvent", lambda *_: self.guarded(app.camera_changed))
        app.plotter.add_key_event("z", lambda: self.guarded(app.zoom_to_selection))
        app.plotter.add_key_event("Escape", lambda: self.guarded(app.clear_selection))
        app.plotter.render_window.AddObserver(
            "WindowResizeEvent", lambda *_: self.guarded(app.relayout))

    def guarded(self, fn, *args) -> None:
        """Call ``fn``; an exception is shown in the window, never raised into VTK."""
        try:
            fn(*args)
        except Exception as err:  # noqa: BLE001 - shown in the window, never a crash
            self.app.report(err)

    # -- camera --------------------------------------------------------------------------

    def _on_start(self, *_):
        self.interacting = True
        self.cancel()

    def _on_drag(self, *_):
        app = self.app
        now = time.perf_counter()
        if now - self._last_drag < app.drag_interval or not app.view_moved():
            return
        self.guarded(app.preview_pass)
        self._last_drag = time.perf_counter()

    def _on_end(self, *_):
        self.interacting = False
        self.guarded(self.app.camera_changed)

    # -- clicks --------------------------------------------------------------------------

    def _on_press(self, obj, _event):
        self._press = obj.GetEventPosition()

    def _on_release(self, obj, _event):
        pos = obj.GetEventPosition()
        if self._press is not None and max(abs(pos[0] - self._press[0]),
                                           abs(pos[1] - self._press[1])) <= CLICK_SLOP:
            self.guarded(self.app.pick_at, *pos)
        self._press = None

    # -- deferred work -------------------------------------------------------------------

    def defer(self, fn) -> None:
        """Run ``fn`` from a one-shot timer (the event loop draws and takes events first)."""
        self.cancel()
        timer = self.app.plotter.iren.interactor.CreateOneShotTimer(FULL_PASS_DELAY_MS)
        self._pending = (timer, fn)

    def cancel(self) -> None:
        """Forget the deferred call, if any (a new interaction began)."""
        if self._pending is not None:
            iren = self.app.plotter.iren
            if iren is not None and iren.interactor is not None:
                iren.interactor.DestroyTimer(self._pending[0])
            self._pending = None

    def _on_timer(self, obj, _event):
        if self._pending is not None and obj.GetTimerEventId() == self._pending[0]:
            _, fn = self._pending
            self._pending = None
            self.guarded(fn)
