//! teleop-slave
