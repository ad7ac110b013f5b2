"""Problems found while exporting, collected in one place.

Approximations are grouped per datablock so the user gets ONE summary warning
that names each material (or light, world, object) and what was approximated.
Fatal problems raise ExportError with a message meant for the user.
"""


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
