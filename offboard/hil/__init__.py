"""Hardware-in-the-loop harness: scenario suites judged by criteria (``offboard hil run``)."""
