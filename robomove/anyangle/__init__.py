"""Any-angle motion: lattice plans turned into straight moves at any angle where clear.

Front door: `AnyAnglePlanner` (robomove.anyangle.planner). The parts, one concept each:
clearance (swept squares against the standing world), motions (a robot's pieces against all
other robots' pieces, and safety when an event stops everybody), pieces (straight moves cut
into short pieces between lattice positions), shortcut (one robot's track made straighter and
earlier), spacetime (which other robots' pieces come near a candidate), reuse (which
robots keep their tracks at an event), planner (the wrapper, the passes and the work count).

The package itself imports nothing, so that robomove.lowerbound can use its clearance module;
import the wrapper from robomove.anyangle.planner.
"""
