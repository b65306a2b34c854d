"""The lab: real autopilots (ArduPilot's ArduPlane SITL, PX4's SIH SITL) run beside the project.

They are the ground truth the fake vehicles (`convoy_mav.sim`) must match. Nothing here builds
them: point `ARDUPLANE` at a binary you built from ArduPilot's source (and `ARDUPLANE_DEFAULTS` at
its `plane.parm`). SITL binds every address, so it is only ever started inside a private network
namespace that has nothing but loopback (`netns.enter_private_netns`).

- `netns`      : detect / enter a private network namespace (loopback only)
- `arduplane`  : build ArduPlane SITL command lines (pure) and run a fleet of them (context manager)
- `px4`        : run a fleet of PX4 SIH fixed-wing instances (PX4_SITL_DIR; one udpin:14550 link)
- `px4_dryrun` : `python -m convoy_mav.lab.px4_dryrun SCENARIO`: the dry run on PX4 SITL
- `record`     : record the fixtures in sitl_tests/data/arduplane/ from the real SITL
- `fidelity`   : the fidelity benchmark, real SITL against the fake vehicles, printed as a table
"""
