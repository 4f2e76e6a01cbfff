"""flexgust_ros: gust response of a highly flexible flying wing (Patil & Taylor, AIAA 2006-1638).

The numerics live in :mod:`flexgust_ros.model` (the nonlinear aeroelastic model) and
:mod:`flexgust_ros.analysis` (trim, linearization, spectra, turbulence, integrators); neither
imports ``rclpy`` nor ``rerun``.  The ROS 2 node (:mod:`flexgust_ros.ros`) and the rerun sink
(:mod:`flexgust_ros.recording`) are thin adapters over them.
"""

__version__ = "0.1.0"
