"""Control maths: pure objects with step(..., dt) and reset(); no clock, no sockets."""
