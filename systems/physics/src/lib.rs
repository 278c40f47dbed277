//! dynaplan physics: one rapier world per episode, living on the episode entity.
//!
//! Fixtures, floors and walls are fixed colliders (containers are hollow boxes); graspable
//! objects are dynamic bodies. After every step the poses set by primitives are pushed into the
//! world, awake worlds are stepped until everything sleeps (with a step cap) in parallel across
//! episodes, and the settled poses are written back to the objects' [`WorldPose`]. Sleeping
//! worlds are not stepped.

use bevy_app::{App, Plugin, Update};
use bevy_ecs::prelude::*;
use dynaplan_core::geom::{Pose as DPose, Vec3};
use dynaplan_core::prelude::{
    EngineConfig, Episode, EpisodeData, EpisodeMembers, EpisodeStatic, EpisodeSystems, ExecMode,
    Kernel, ObjId, ObjKind, ObjectInfo, PendingSettle, Phase, RobotLink, RobotState, SimState,
    WorldPose,
};
use dynaplan_core::world::CONTAINER_WALL;
use nalgebra::{Quaternion, UnitQuaternion};
use rapier3d::math::{Pose, Rotation, Vector};
use rapier3d::prelude::{ColliderBuilder, PhysicsWorld, RigidBodyBuilder, RigidBodyHandle};
use rayon::prelude::*;

/// Physics stages, in order, inside [`EpisodeSystems::Physics`].
#[derive(SystemSet, Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum PhysicsSystems {
    Init,
    Sync,
    Step,
    Writeback,
}

/// Settling limits.
#[derive(Resource, Clone, Copy, Debug)]
pub struct PhysicsConfig {
    /// Most simulation steps per settle (at 60 Hz).
    pub max_settle_steps: u32,
}

impl Default for PhysicsConfig {
    fn default() -> Self {
        Self {
            max_settle_steps: 240,
        }
    }
}

/// The episode's rapier world and the body of each object (None for fixed ones).
#[derive(Component)]
pub struct EpisodePhysics {
    pub world: PhysicsWorld,
    pub bodies: Vec<Option<RigidBodyHandle>>,
    /// Simulation steps taken so far (for benchmarks and logs).
    pub steps: u64,
    /// Steps taken in the last settle.
    pub last_settle_steps: u32,
    /// Bodies were moved or woken since the last settle.
    pub dirty: bool,
    /// The held object and what rides with it, as of the last sync (out of the world until
    /// put down; their poses are not written back).
    carried: Vec<ObjId>,
}

impl EpisodePhysics {
    /// Whether any enabled dynamic body is awake.
    pub fn awake(&self) -> bool {
        self.bodies.iter().flatten().any(|&h| {
            let b = &self.world.bodies[h];
            b.is_enabled() && !b.is_sleeping()
        })
    }
}

#[derive(Default)]
pub struct PhysicsPlugin;

impl Plugin for PhysicsPlugin {
    fn build(&self, app: &mut App) {
        app.init_resource::<PhysicsConfig>()
            .configure_sets(
                Update,
                (
                    PhysicsSystems::Init,
                    PhysicsSystems::Sync,
                    PhysicsSystems::Step,
                    PhysicsSystems::Writeback,
                )
                    .chain()
                    .in_set(EpisodeSystems::Physics),
            )
            .add_systems(
                Update,
                (
                    // Apps that keep the plugin in a symbolic run (the runner leaves it out)
                    // build no rapier worlds.
                    init_episode_physics
                        .run_if(|c: Res<EngineConfig>| c.mode == ExecMode::Physical)
                        .in_set(PhysicsSystems::Init),
                    sync_bodies.in_set(PhysicsSystems::Sync),
                    step_awake_worlds.in_set(PhysicsSystems::Step),
                    write_back_poses.in_set(PhysicsSystems::Writeback),
                ),
            );
    }
}

fn to_rapier(p: &DPose) -> Pose {
    let q = p.rot.quaternion();
    Pose::from_parts(
        Vector::new(p.pos.x, p.pos.y, p.pos.z),
        Rotation::from_xyzw(q.i, q.j, q.k, q.w),
    )
}

fn from_rapier(p: &Pose) -> DPose {
    let t = p.translation;
    let r = p.rotation;
    DPose {
        pos: Vec3::new(t.x, t.y, t.z),
        rot: UnitQuaternion::from_quaternion(Quaternion::new(r.w, r.x, r.y, r.z)),
    }
}

fn cuboid(world: &mut PhysicsWorld, min: Vec3, max: Vec3) {
    let c = (min + max) * 0.5;
    let h = (max - min) * 0.5;
    if h.x <= 0.0 || h.y <= 0.0 || h.z <= 0.0 {
        return;
    }
    world.insert(
        RigidBodyBuilder::fixed().translation(Vector::new(c.x, c.y, c.z)),
        ColliderBuilder::cuboid(h.x, h.y, h.z).friction(0.8),
    );
}

/// Build the rapier world of an episode from its static data and current poses.
pub fn build_world(es: &EpisodeStatic, st: &SimState) -> EpisodePhysics {
    let mut world = PhysicsWorld {
        gravity: Vector::new(0.0, 0.0, -9.81),
        ..Default::default()
    };
    let mut bodies = vec![None; es.objs.len()];
    for w in &es.walls {
        cuboid(&mut world, w.min, w.max);
    }
    for (i, o) in es.objs.iter().enumerate() {
        let a = st.aabb(es, i as ObjId);
        match o.kind {
            ObjKind::Floor => cuboid(&mut world, a.min, a.max),
            ObjKind::Fixture => match o.interior {
                Some(t) => {
                    let t = t.max(CONTAINER_WALL);
                    let (mn, mx) = (a.min, a.max);
                    cuboid(&mut world, mn, Vec3::new(mx.x, mx.y, mn.z + t));
                    if !o.open_top {
                        cuboid(&mut world, Vec3::new(mn.x, mn.y, mx.z - t), mx);
                    }
                    cuboid(&mut world, mn, Vec3::new(mn.x + t, mx.y, mx.z));
                    cuboid(&mut world, Vec3::new(mx.x - t, mn.y, mn.z), mx);
                    cuboid(&mut world, mn, Vec3::new(mx.x, mn.y + t, mx.z));
                    cuboid(&mut world, Vec3::new(mn.x, mx.y - t, mn.z), mx);
                }
                None => cuboid(&mut world, a.min, a.max),
            },
            ObjKind::Movable => {
                let h = o.half;
                let pose = &st.objs[i].pose;
                let b = world.insert_body(
                    RigidBodyBuilder::dynamic()
                        .pose(to_rapier(pose))
                        .linear_damping(0.5)
                        .angular_damping(0.5),
                );
                // Vessels with a cavity are hollow (floor and four walls); others are solid.
                let parts: Vec<(Vec3, Vec3)> = match o.interior {
                    Some(t) => dynaplan_core::geom::vessel_shell(h, t).to_vec(),
                    None => vec![(Vec3::zeros(), h)],
                };
                for (c, e) in parts {
                    let col = ColliderBuilder::cuboid(e.x, e.y, e.z)
                        .translation(Vector::new(c.x, c.y, c.z))
                        .friction(0.8)
                        .density(400.0);
                    world.insert_collider(col, Some(b));
                }
                if st.is_held(i as ObjId) {
                    world.bodies[b].set_enabled(false);
                }
                bodies[i] = Some(b);
            }
        }
    }
    EpisodePhysics {
        world,
        bodies,
        steps: 0,
        last_settle_steps: 0,
        dirty: true,
        carried: vec![],
    }
}

/// Step until every dynamic body sleeps or the cap is reached; returns the steps taken.
pub fn settle(p: &mut EpisodePhysics, cap: u32) -> u32 {
    let mut n = 0;
    while n < cap && (p.dirty || p.awake()) {
        p.world.step();
        p.dirty = false;
        n += 1;
    }
    p.steps += n as u64;
    p.last_settle_steps = n;
    n
}

type ObjPoses<'w, 's> =
    Query<'w, 's, (&'static mut WorldPose, &'static ObjectInfo), Without<RobotLink>>;

/// Create the rapier world of new episodes and settle their initial placements.
pub fn init_episode_physics(
    mut commands: Commands,
    episodes: Query<(Entity, &EpisodeData, &Kernel), Without<EpisodePhysics>>,
) {
    for (e, data, kernel) in &episodes {
        let p = build_world(&data.0, &kernel.0);
        commands.entity(e).insert(p);
    }
}

/// The objects physics leaves alone while the robot holds something: the held object and what
/// rides on or in it ([`dynaplan_core::riders`]); they move with the hand, not by gravity.
fn carried(
    es: &EpisodeStatic,
    members: &EpisodeMembers,
    robot: &RobotState,
    objects: &ObjPoses,
) -> Vec<ObjId> {
    let Some(h) = robot.held else {
        return vec![];
    };
    let pose = |o: ObjId| {
        objects
            .get(members.entities()[o as usize])
            .map_or_else(|_| dynaplan_core::geom::Pose::default(), |(p, _)| p.0)
    };
    let mut v = dynaplan_core::riders::riders_with(es, h, None, pose);
    v.push(h);
    v
}

/// Push poses set by primitives into the physics world (held objects, and what they carry,
/// are taken out of it).
pub fn sync_bodies(
    mut episodes: Query<(
        &EpisodeData,
        &EpisodeMembers,
        &RobotState,
        &mut EpisodePhysics,
        &PendingSettle,
    )>,
    objects: ObjPoses,
) {
    for (data, members, robot, mut phys, settle) in &mut episodes {
        let phys = &mut *phys;
        phys.carried = carried(&data.0, members, robot, &objects);
        for (i, h) in phys.bodies.iter().enumerate() {
            let Some(h) = *h else { continue };
            let held = phys.carried.contains(&(i as ObjId));
            let body = &mut phys.world.bodies[h];
            if held {
                if body.is_enabled() {
                    body.set_enabled(false);
                }
                continue;
            }
            let Ok((pose, _)) = objects.get(members.entities()[i]) else {
                continue;
            };
            let requested = settle.0.iter().any(|(o, _)| *o as usize == i);
            let cur = from_rapier(body.position());
            let moved = (cur.pos - pose.0.pos).norm() > 1e-4;
            if !body.is_enabled() {
                body.set_enabled(true);
            }
            if moved || requested {
                body.set_position(to_rapier(&pose.0), true);
                body.set_linvel(Vector::ZERO, true);
                body.set_angvel(Vector::ZERO, true);
                body.wake_up(true);
                phys.dirty = true;
            }
        }
    }
}

/// Step every awake episode world until it sleeps, in parallel across episodes. A world whose
/// episode waits on an agent (planner or guard) is paused, so trajectories never depend on how
/// long an agent server takes to answer.
pub fn step_awake_worlds(
    config: Res<PhysicsConfig>,
    mut worlds: Query<(&mut EpisodePhysics, &Episode)>,
) {
    let mut awake: Vec<Mut<EpisodePhysics>> = vec![];
    for (mut p, ep) in &mut worlds {
        if matches!(
            ep.phase,
            Phase::Waiting | Phase::Reviewing | Phase::Perturbing
        ) {
            continue;
        }
        if p.dirty || p.awake() {
            awake.push(p);
        } else if p.last_settle_steps != 0 {
            p.last_settle_steps = 0;
        }
    }
    let cap = config.max_settle_steps;
    awake.par_iter_mut().for_each(|p| {
        settle(p, cap);
    });
}

/// Write settled body poses back to the objects (not to the held object and what it carries).
pub fn write_back_poses(
    episodes: Query<(&EpisodeMembers, &EpisodePhysics)>,
    mut objects: ObjPoses,
) {
    for (members, phys) in &episodes {
        if phys.last_settle_steps == 0 {
            continue;
        }
        for (i, h) in phys.bodies.iter().enumerate() {
            let Some(h) = *h else { continue };
            if phys.carried.contains(&(i as ObjId)) {
                continue;
            }
            let p = from_rapier(phys.world.bodies[h].position());
            if let Ok((mut pose, _)) = objects.get_mut(members.entities()[i])
                && (pose.0.pos - p.pos).norm() > 1e-5
            {
                pose.0 = p;
            }
        }
    }
}
