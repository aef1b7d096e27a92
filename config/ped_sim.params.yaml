# Every parameter of sim_node (node ped_sim) at its default, generated from the node's
# declarations: python -m ped_sim_ros.ros.params_file config/ped_sim.params.yaml
# Use: sim_node --ros-args --params-file config/ped_sim.params.yaml
#      ped-sim run SCENARIO --ros-args --params-file FILE
#      ros2 launch ped_sim_ros ped_sim.launch.py params_file:=FILE
# Doubles must keep their decimal point (1.0, not 1). A scenario's ros: section and
# the scenario node's world/model settings are applied after start-up and win.

/**/ped_sim:
  ros__parameters:

    # ---- the node's own
    # rclpy's: the node's ROS clock follows /clock (true in a Nav2 stack); the simulation steps and publishes the same either way: it is the source of /clock
    use_sim_time: false
    # rclpy's: serve ~/get_type_description; read-only (start-up only)
    start_type_description_service: true
    # frame of every header and of every request pose; read-only (start-up only)
    frame_id: "map"
    # pedestrians, pedestrians_cloud, pedestrian_markers per second of sim time [Hz]; range 0.1 .. 1000.0
    publish_rate: 20.0
    # sim seconds per wall second; 0 = as fast as possible; range 0.0 .. 1000.0
    real_time_factor: 1.0
    # topic of the sim time (rosgraph_msgs/Clock); absolute by default, so a namespace does not move it (as Gazebo); read-only (start-up only)
    clock_topic: "/clock"
    # start paused (the scenario node unpauses once the crowd is in); read-only (start-up only)
    start_paused: false
    # seed of the simulation's random numbers; a reset reseeds with it; range 0 .. 4611686018427387904
    seed: 0
    # spawn requests beyond this many live walkers are refused; the range is what the memory budget (PED_SIM_MEMORY_BUDGET, default 4 GiB) holds at 3500 bytes per walker, less what the world's grids take (scenario/limits.py); range 1 .. 1137255
    max_walkers: 200000
    # publish pedestrian_markers (skipped anyway with no subscriber)
    publish_markers: true
    # arrow length = speed x marker_scale [s]; range 0.0 .. 100.0
    marker_scale: 1.0
    # trail_potential messages per second of sim time [Hz]; range 0.01 .. 100.0
    trail_rate: 1.0
    # active_walker: |V_tr| shown as 100 in trail_potential; 0 = lattice.saturation if set, else q T (one walker's steady marking); range 0.0 .. 1000000000000.0
    trail_reference: 0.0
    # cell size of the map topic for vector walls [m]; range 0.01 .. 10.0
    map_resolution: 0.1
    # Nav2 map YAML (map_server format) loaded as walls at start-up; the world bounds become the map's extent
    map_file: ""
    # goal radius of spawn_walker when tolerance is 0 [m]; range 0.01 .. 100.0
    default_goal_radius: 0.5
    # a start closer than this to a wall is refused [m]; range 0.0 .. 5.0
    spawn_clearance: 0.2
    # the force kernel uses all cores from this many walkers on (fewer: one thread, which is faster for small crowds); 0 = always; range 0 .. 1000000000
    parallel_min_walkers: 2000
    # distinct goals kept (each costs a route field when walls exist); a reset forgets them; range 1 .. 100000
    max_destinations: 256

    # ---- world.*
    # [xmin, ymin, xmax, ymax] of the world [m]; walkers further than 5 m outside are removed
    world.bounds: [0.0, 0.0, 50.0, 50.0]
    # x wraps around (corridor without ends)
    world.periodic_x: false
    # wall polylines, one string each: 'x0,y0 x1,y1 ...' [m]
    world.walls: []
    # obstacle polygons, one string each: 'x0,y0 x1,y1 x2,y2 ...'
    world.obstacles: []

    # ---- the node's own
    # nav_msgs/Odometry topics of robots (twist in child_frame_id)
    robot_odometry_topics: []
    # geometry_msgs/PoseStamped topics of robots (velocity from successive poses)
    robot_pose_topics: []
    # body radius of a robot [m]; range 0.0 .. 10.0
    robot_radius: 0.3
    # strength of a robot's repulsion [m^2/s^2] (default: the pedestrians' default V0); range 0.0 .. 1000.0
    robot_V0: 2.5
    # a robot silent for this long (wall s) stops repelling; 0 = never; range 0.0 .. 1000000.0
    robot_timeout: 1.0
    # built-in robots, one JSON or YAML mapping each: name, start, model, radius, limits, goal, frames, sensors (docs/ros_interface.md#built-in-robots)
    robots: []
    # sensors of external robots, one mapping each: robot (its topic's namespace), frame, mount, scan, people
    robot_sensors: []
    # a walker's body disc: no walker steps it into a robot's footprint; overlap = contact [m]; range 0.01 .. 5.0
    walker_body_radius: 0.2
    # <robot>/social_metrics per second of sim time [Hz]; range 0.01 .. 100.0
    social_metrics_rate: 1.0
    # social_force (Eq1-Eq9, optional trails) or active_walker (lattice model of non-directed trails, Fig. 5)
    model: "social_force"

    # ---- social_force.*
    # relaxation time of the driving term (Eq3) [s]; symbol tau_alpha; source [HM95]; range 0.01 .. 100.0
    social_force.tau: 0.5
    # strength of the pedestrian repulsion potential (Eq5, Eq6) [m^2/s^2]; symbol V^0_alpha_beta; source [S] (HM95: 2.1); range 0.0 .. 1000.0
    social_force.V0: 2.5
    # range of the pedestrian repulsion potential V(b) = V0 exp(-b/sigma) [m]; symbol sigma; source [HM95]; must be > 0.0; range 0.0 .. 10.0
    social_force.sigma: 0.3
    # strength of the border repulsion potential (Eq4) [m^2/s^2]; symbol U^0_alpha_B; source [HM95]; range 0.0 .. 10000.0
    social_force.U0: 10.0
    # range of the border repulsion U(d) = U0 exp(-d/R) [m]; symbol R; source [S] (HM95: 0.2); must be > 0.0; range 0.0 .. 10.0
    social_force.R: 0.1
    # time of one step in the ellipse of Eq7: s_beta = v_beta * step_time. Not the integration step. Scenarios may override it (docs/results.md) [s]; symbol Delta t (Eq7); source [S] (HM95: 2 s; 0.4 s in later implementations); range 0.0 .. 10.0
    social_force.step_time: 0.8
    # half angle of the field of view; forces from outside it are weighted by c [deg]; symbol phi (2phi = 200 deg); source [HM95]; range 0.0 .. 180.0
    social_force.phi_deg: 100.0
    # weight of influences from behind [1]; symbol c; source [S] (HM95: 0.5); range 0.0 .. 1.0
    social_force.c: 0.3
    # speed cap v_max = 1.3 v0 [1]; symbol v_max / v0; source [HM95]; range 1.0 .. 10.0
    social_force.max_speed_factor: 1.3
    # mean of the normal distribution of desired speeds (Eq2) [m/s]; symbol <v0>; source [HM95], Weidmann 1993; range 0.0 .. 10.0
    social_force.speed_mean: 1.34
    # standard deviation of desired speeds [m/s]; symbol sqrt(sigma) of Eq2; source [HM95]; range 0.0 .. 10.0
    social_force.speed_std: 0.26
    # desired speeds are drawn from N(mean, std^2) truncated to [speed_min, speed_max] [m/s]; source [P] truncation: 3.1 sd below the mean, 0.1 % of draws; range 0.0 .. 10.0
    social_force.speed_min: 0.5
    # upper truncation of desired speeds [m/s]; source [P] truncation: 3.3 sd above the mean; must be > 0.0; range 0.0 .. 10.0
    social_force.speed_max: 2.2
    # strength of the white-noise fluctuation term of Eq1: dv += noise*sqrt(dt)*N(0,1) per axis, from the run's seeded generator; breaks exact ties such as two walkers meeting head-on [m/s^(3/2)]; symbol sqrt(2 D_v); source [P] sized in docs/physics.md (Fluctuations), kept by [S]: no published value; a free walker's velocity then varies by noise sqrt(tau/2) = 0.05 m/s per axis, a fifth of the spread of desired speeds (0.26 m/s, [HM95]); range 0.0 .. 100.0
    social_force.noise: 0.1
    # pairs with semi-minor axis b > cutoff do not interact; the neglected force per pair is at most V0/sigma * exp(-cutoff/sigma) * A/cutoff, A the semi-major axis of the partner's ellipse at b = cutoff [m]; symbol b_c; source [P] e^{-b_c/sigma} = 0.13 % of V0/sigma at 2 m (forces.cutoff_force_error); range 0.1 .. 20.0
    social_force.cutoff: 2.0
    # borders farther than this exert no force [m]; symbol d_c; source [P] U0/R exp(-1.5/R) = 3e-5 m/s^2 (R = 0.1 m; 0.028 at HM95's 0.2 m); range 0.1 .. 20.0
    social_force.wall_cutoff: 1.5
    # axis of beta's ellipse in Eq7: 'velocity' s = v_beta step_time (where beta goes), 'desired' s = |v_beta| step_time e_beta (where beta wants to go; the paper's formula); symbol e_beta (Eq7); source desired: [HMS94] Eq7 and [HM95] as written (v_beta Delta t e_beta, e_beta the desired direction); velocity: [P] the paper's text ('directed into the direction of motion'), later implementations; one of velocity, desired
    social_force.ellipse_axis: "velocity"
    # integration step of the semi-implicit Euler scheme [s]; symbol Delta t (integration); source [P] stability test in test/test_core.py; range 0.001 .. 0.5
    social_force.dt: 0.05

    # ---- trail.*
    # trail formation on: walkers leave footprints Q_a (prod) that decay with T (diffgl) and feel the force -grad V_tr; source [HMS94]
    trail.enabled: false
    # strength of the attraction of new markings (advantage of existing trails) [1/s]; symbol q; source [HMS94] prod; value free (the paper gives none); range 0.0 .. 10000.0
    trail.q: 0.0
    # durability of the markings (decay rate 1/T) [s]; symbol T; source [HMS94] diffgl; value free; must be > 0.0; range 0.0 .. 10000000.0
    trail.T: 100.0
    # cell size of the trail grid [m]; source [P]; range 0.01 .. 10.0
    trail.resolution: 0.25
    # amplitude of the footprint shape V_a(b) = V0 exp(-b/sigma) [m^2/s^2]; symbol V_a(0); source [HMS94] same shape as the repulsion (prod); range 0.0 .. 1000.0
    trail.V0: 2.1
    # range of the footprint shape [m]; symbol sigma; source [HMS94] same shape as the repulsion (prod); must be > 0.0; range 0.0 .. 10.0
    trail.sigma: 0.3
    # footprints are stamped only where b <= cutoff (truncation of Q_a) [m]; symbol b_tr; source [P] 5 sigma: the stamp is cut where V_a(b) < 0.7 % of V0; mass lost 4.0 % (standing walker) .. 1.6 % (walking, s = 2.7 m), docs/trails.md; must be > 0.0; range 0.0 .. 50.0
    trail.cutoff: 1.5
    # trail time step in integration steps: each walker stamps every stride-th step (staggered by id) with weight stride*dt; the discretised sum of intdar with Delta t = stride*dt. Larger values cut the production cost by stride [steps]; symbol Delta t_tr / Delta t; source [P] 1 = the paper's discretised sum with the integration step; range 1 .. 1000
    trail.stride: 1
    # reference strength of the OccupancyGrid mapping: value = round(100 min(1, -V_tr / V_ref)); fixed, never a per-frame rescale [m^2/s^2]; symbol V_ref; source [P] 0 = q T V0, the steady state of one walker standing still (prod, diffgl); range 0.0 .. 1000000000000.0
    trail.occupancy_ref: 0.0
    # how trails act on walkers: 'force' adds -grad V_tr to the acceleration (HMS94); 'direction' turns the desired direction, e_a = [e_a^0 + attractiveness * grad G_vis] / |...|, G_vis = visibility-smoothed -V_tr / (q T V0) (HKM97), no trail force; source force: [HMS94] V_tot = V_B + V_int + V_tr; direction: [HKM97, HSKM97] e_a ~ e_a^0 + grad V_tr (later formulation); one of force, direction
    trail.coupling: "force"
    # coupling='direction' only: weight of the gradient of the seen ground structure G_vis (dimensionless, 1 = a spot where one walker stood for ever) in the desired direction; 0 = the plain model [m]; symbol kappa; source [HKM97] relative attractiveness of trails; value free [P] (docs/trails.md, direction coupling); range 0.0 .. 1000000.0
    trail.attractiveness: 0.0
    # coupling='direction' only: range over which walkers see trails, G_vis(r) = sum_r' e^{-|r - r'|/sigma_vis} G(r') / sum_r' e^{-|r - r'|/sigma_vis} [m]; symbol sigma_vis; source [HKM97] visibility exp(-|r - r'|/sigma); value free [P]; must be > 0.0; range 0.0 .. 100.0
    trail.visibility: 3.0
    # coupling='direction' only: use only the part of grad G_vis across e_a^0, so trails turn walkers by less than 90 degrees and never turn them back; source [P] (docs/trails.md: with the full gradient walkers circle the maxima of G_vis next to the entries once kappa |grad G_vis| > 1)
    trail.sideways: false
    # if > 0, footprints are weighted by max(1 - G/G_max, 0), G = -V_tr / (q T V0), so the ground structure saturates at G_max (any coupling); 0 = off (the paper's linear production) [1]; symbol G_max; source [HKM97] saturation I (1 - G/G_max) of the ground structure; value free [P]; range 0.0 .. 1000000000000.0
    trail.saturation: 0.0
    # coupling='direction' only: G_vis is recomputed (one FFT convolution of the grid) at most this often; 0 = every step [s]; source [P] trails change on the time scale T >> 1 s; range 0.0 .. 1000000.0
    trail.view_interval: 1.0

    # ---- lattice.*
    # lattice width (sites per row) and height (rows); H even if periodic [sites]; symbol W x H; source [HMS94] Fig. 5
    lattice.size: [100, 100]
    # number of active walkers [1]; symbol N; source [HMS94] Fig. 5; range 1 .. 10000000
    lattice.n_walkers: 100
    # time steps of run() [tau]; source [HMS94] Fig. 5; range 0 .. 1000000000
    lattice.steps: 5000
    # strength of one marking: each walker adds -q at its site per step [V per step]; symbol q; source [HMS94] delta production term; value [P] (sets the unit of V); range 0.0 .. 1000000.0
    lattice.q: 1.0
    # durability: markings decay by exp(-1/T) per step [tau]; symbol T; source [HMS94] diffgl; value [P] (pilot, docs/physics.md, Non-directed trails); must be > 0.0; range 0.0 .. 1000000000.0
    lattice.T: 1000.0
    # friction coefficient: the drift is -(1/gamma) grad V [1/tau]; symbol gamma; source [HMS94] frank1, frank2; value [P]; must be > 0.0; range 0.0 .. 1000000000.0
    lattice.gamma: 1.0
    # diffusion constant; choice weights exp(-V/(kappa gamma D)); 0 = always the strongest marking [a^2/tau]; symbol D; source [HMS94] frank2; value [P] = 0.7 D_crit (docs/nondirected.md); range 0.0 .. 1000000000000.0
    lattice.D: 1.75
    # neighbours considered: 3 forward (+-60 deg), 5 (all but back), 6 (all) [sites]; symbol angle of view; source [HMS94] text; 3 = +-60 deg [P]; one of 3, 5, 6; range 1 .. 6
    lattice.view: 3
    # periodic (torus; an extension, the paper's lattice has edges) or reflecting (walkers stay inside); source [P]; one of periodic, reflecting
    lattice.boundary: "periodic"
    # all walkers start at the central site, or at uniformly random sites; source [HMS94] Fig. 5 (middle); one of center, uniform
    lattice.start: "center"
    # seed of the random numbers (numpy PCG64); source [P]; range 0 .. 9223372036854775807
    lattice.seed: 0
    # choice of the next site: 'boltzmann' (extension; D sets theta) or 'paper' (the paper's rule; p_random sets the share of random steps); source boltzmann: [P] extension (weights exp(-V/theta)); paper: [HMS94] verbal rule (strongest marking, random with probability p_random); one of boltzmann, paper
    lattice.rule: "boltzmann"
    # rule 'paper' only: probability that a step ignores the markings and goes to a random site of the view [1]; source [HMS94] 'a certain probability'; value [P]: with the paper's linear production 0.2 gives a trail system (top-5 % share 0.6, docs/nondirected.md); range 0.0 .. 1.0
    lattice.p_random: 0.2
    # if > 0, production -q (1 + V/V_max) keeps V >= -V_max; 0 or None = off (then the walkers condense into a few small loops instead of a trail system) [V]; symbol V_max; source [P] extension (the paper's production is linear), cf. G_max of HKM97; 10 q: docs/nondirected.md; range 0.0 .. 1000000000000.0
    lattice.saturation: 10.0
    # False: walkers ignore the markings (no-feedback control); the markings are still produced so that they can be measured; source [P] control
    lattice.feedback: true
    # lattice spacing, only for Cartesian output (positions_xy, field_to_grid) [m]; symbol a; source [P]; must be > 0.0; range 0.0 .. 1000000.0
    lattice.spacing: 1.0
    # seconds of simulated time per lattice step, only for clocks and durations outside the model (ROS /clock, MCAP time stamps); no effect on the dynamics [s]; symbol tau; source [P]; must be > 0.0; range 0.0 .. 1000000.0
    lattice.step_time: 1.0
