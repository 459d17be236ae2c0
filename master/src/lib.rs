//! teleop-master
