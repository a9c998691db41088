"""Section V's experiments without ROS: scenarios, the headless closed loop, metrics, the study and
sweep of many runs, and their figures. Nothing here imports rclpy or a message package
(tests/unit/test_architecture.py keeps it so): a Dask worker needs this package and the plain
modules of pendulum_sim, aofc_controller and reference_gen, and no ROS."""
