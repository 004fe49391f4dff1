"""The world's bookkeeping without ROS or a clock: forces in, the lockstep barrier, relays out.

- ``inbox.ForceInbox``: validates, bounds and keeps the newest force of every sender.
- ``barrier.StepBarrier``: which senders a step waits for, missed steps, absent senders.
- ``relays.RelayNetwork``: range-gated relays through injected drops and delays.

``world_sim_node`` moves data between topics and these; the tests drive them directly.
"""
