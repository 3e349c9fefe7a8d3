"""The paper's pneumatic servo, in a room of its own: the nonlinear model
(:mod:`~qftopt.servo.model`), the ``simulation:`` section (:mod:`~qftopt.servo.section`), the
closed-loop runs (:mod:`~qftopt.servo.simulation`), the simulated frequency-response
measurements (:mod:`~qftopt.servo.measure`), and the servo as a
:class:`~qftopt.validation.NonlinearModel` (:mod:`~qftopt.servo.validation`), the way the report
and the CLI reach it.
"""
