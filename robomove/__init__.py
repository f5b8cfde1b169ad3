"""robomove: plan, check and animate many square robots in a non-rectangular workspace."""

__version__ = "0.1.0"
