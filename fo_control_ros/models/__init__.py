"""ROS-free models: quadrotor attitude plant with actuators, vehicles, reference model, dead zone,
PFC.

Modules: kinematics (ZYX Euler / quaternion), vehicle (load_vehicle, X mixer), options
(PlantOptions), plant (AttitudePlant, Measurement), reference (ReferenceModel), deadzone (DeadZone,
smooth inverse), pfc (owner: controllers).
"""
