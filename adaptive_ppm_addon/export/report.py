"""Problems found while exporting, collected in one place.

Approximations are grouped per datablock so the user gets ONE summary warning
that names each material (or light, world, object) and what was approximated.
Fatal problems raise ExportError with a message meant for the user.

A render job (one F12, one animation, one headless command) says each warning
once: the frames of an animation export the same materials again and again.
"""
from contextlib import contextmanager


class ExportError(Exception):
    """The scene cannot be rendered; the message says why and what to fix."""


class ExportReport:
    def __init__(self):
        # kind -> datablock name -> list of notes, in the order found
        self._approximations = {}
        self.warnings = []

    def approximate(self, kind, name, note):
        notes = self._approximations.setdefault(kind, {}).setdefault(name, [])
        if note not in notes:
            notes.append(note)

    def warn(self, message):
        if message not in self.warnings:
            self.warnings.append(message)

    def approximated(self, kind):
        """{name: [notes]} of one kind ('Material', 'World', 'Light', ...)."""
        return dict(self._approximations.get(kind, {}))

    def summary(self):
        """One line per kind: "Approximated materials: 'A' (x; y), 'B' (z)"."""
        lines = []
        for kind, by_name in self._approximations.items():
            parts = [f"'{name}' ({'; '.join(notes)})" for name, notes in by_name.items()]
            lines.append(f"Adaptive PPM approximated {kind.lower()}s: " + ", ".join(parts))
        return lines

    def messages(self):
        """All warnings for self.report({'WARNING'}, ...): the summaries first."""
        return self.summary() + list(self.warnings)

    def messages_to_say(self):
        """messages() less those the current render job has said already."""
        return render_job.unsaid(self.messages())


class RenderJob:
    """The warnings said since the render job began.

    Blender starts a job with the render_init handler (once for a whole
    animation); a headless command that renders frame after frame holds one
    job around all of them (hold()), so render_init does not start another.
    """

    def __init__(self):
        self._said = set()
        self._held = False

    def begin(self, *_handler_arguments):
        if not self._held:
            self._said.clear()

    @contextmanager
    def hold(self):
        self._said.clear()
        self._held = True
        try:
            yield self
        finally:
            self._held = False

    def unsaid(self, messages):
        fresh = [m for m in messages if m not in self._said]
        self._said.update(fresh)
        return fresh


render_job = RenderJob()


def _begin_render_job(*arguments):
    render_job.begin(*arguments)


def register():
    """Start a job at each render_init (persistent: opening a file must not drop it)."""
    import bpy
    bpy.app.handlers.persistent(_begin_render_job)
    if _begin_render_job not in bpy.app.handlers.render_init:
        bpy.app.handlers.render_init.append(_begin_render_job)


def unregister():
    import bpy
    if _begin_render_job in bpy.app.handlers.render_init:
        bpy.app.handlers.render_init.remove(_begin_render_job)
