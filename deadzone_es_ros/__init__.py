"""deadzone_es_ros: discrete-time extremum seeking for dead-zone compensation (Novita thesis).

The core modules (``dead_zone``, ``models``, ``lqg``, ``plant``, ``extremum_seeker``,
``simulation``, ``config``, ``summary``) import no ROS; the ``nodes`` package holds the
thin rclpy adapters over the very same step functions.
"""

__version__ = "0.1.0"
