"""Control: quaternion algebra, LQR/TVLQR, closed-loop tracking."""
