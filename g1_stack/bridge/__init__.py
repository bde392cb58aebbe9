"""The controller bridge to a robot over DDS: Unitree's wire types, CRC, the DDS robot
backend, the loco RPC, and the DDS sim server that answers like a G1."""
