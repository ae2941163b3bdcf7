"""The CAN side of the cell: bus configuration and logging, CiA 402 arm driver, suction I/O node."""
