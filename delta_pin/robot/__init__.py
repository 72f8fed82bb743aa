"""The robot: its parameters, URDF, closed-chain model, kinematics and checks.

The lowest layer above the errors: nothing here imports a controller, a simulation or a
study.
"""
