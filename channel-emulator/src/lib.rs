//! teleop-channel-emulator
