"""Integer kernel codes of the force-element models (one per model, never reused).

Codes are grouped: 1-19 dampers, 20-39 springs, 40-59 tires and contact.
"""

LINEAR_DAMPER = 1
BILINEAR_DAMPER = 2
TABLE_DAMPER = 3
BESINGER_DAMPER = 4
BOUC_WEN = 5

LINEAR_SPRING = 20
POLYNOMIAL_SPRING = 21
PROGRESSIVE_SPRING = 22
STOP_SPRING = 23
FANCHER_LEAF = 24
AIR_SPRING = 25

POINT_TIRE = 40

LINEARIZED = 60

# controlled elements (their command is written by the controllers of the engine)
VARIABLE_DAMPER = 6
FORCE_ACTUATOR = 7
IDEAL_ACTUATOR = 8
MR_BINGHAM = 9
MR_BOUC_WEN = 10
