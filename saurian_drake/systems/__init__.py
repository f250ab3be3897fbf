"""The systems layer: Drake systems (the station, the controller, the CAN hardware, the
emulator) and the typed scenario that configures them.

Imports the gaits and model layers, never experiments or cli.
"""
