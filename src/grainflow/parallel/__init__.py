"""Domain decomposition over MPI ranks: the communicator, the Cartesian block split of the
structured grid and the halo exchange of cell fields.

The layer sits above ``numerics`` and below the engines. MPI comes from the optional extra
``pip install 'grainflow[mpi]'`` (mpi4py and an MPI runtime wheel); without it every module
here works on one rank through :class:`grainflow.parallel.communicator.SerialCommunicator`,
so serial runs need no MPI at all.
"""
