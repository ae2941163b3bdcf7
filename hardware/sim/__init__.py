"""A simulated arm on python-can's virtual bus: CiA 402 drives and a suction I/O node, coupled to MuJoCo."""
