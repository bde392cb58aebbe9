"""The planner's simulator side: labelled data sets (``labels``, ``generate``) and the held-out evaluation that
renders its scenes the same way (``evaluate``). The one part of ``planner/`` that imports the simulator
(``g1_stack.sim``); the model, training and inference never do."""
