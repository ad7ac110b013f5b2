"""The machine's load as every benchmark prints it beside its figures: the 1, 5 and 15 minute load
averages, two decimals each (a figure measured under load says so)."""
from __future__ import annotations

import os


def load_average() -> str:
    return " ".join(f"{x:.2f}" for x in os.getloadavg())
