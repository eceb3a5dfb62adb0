//! The real-time control thread that hosts a [`crate::control_loop::ControlLoop`] for the GUI.
