"""Everything MAVLink: the only package that imports pymavlink's dialect (codec.py sets
MAVLINK20 first), the HIL messages both ways, PX4 modes, mission items, parameters."""
