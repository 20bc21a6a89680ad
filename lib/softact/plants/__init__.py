"""What stands in for hardware: the actuators' twins and seed 002's pressure loop.

=================  ===========================================================================
``hbma``           seed 000's ballooning membrane behind the virtual rig
``sbpsa``          seed 001's spatial bending actuator, and its log files
``pressure_loop``  seed 002's pump, accumulator, chamber and exhaust valve at 1 kHz
=================  ===========================================================================
"""

__all__ = ["hbma", "sbpsa", "pressure_loop"]
