//! An episode source: a world together with where its map and start poses
//! come from, and the seeded stream that draws them at every reset.

use std::sync::Arc;

use crate::bytes::{self, Reader, Writer};
use crate::config::{Config, SensorKind};
use crate::episode::scenario::{self, Rect, Scenario};
use crate::error::{Error, Result};
use crate::grid::map::Map;
use crate::rng::Rng;
use crate::world::model::MapModel;
use crate::world::{EpisodeCache, World, MAX_ROBOTS};

/// Draws of a start position before giving up on a crowded zone.
const START_TRIES: usize = 20_000;
/// Robots drawn at reset stand at least this far apart where the zone has
/// room (parked robots do not share a spot, and paths that start apart
/// overlap less); crowded zones fall back to `START_GAP`.
const START_SPREAD: f64 = 1.5;
/// Least extra gap between robots drawn at reset, metres.
const START_GAP: f64 = 0.1;

/// What an env is built from; `None` fields take the scenario's defaults.
#[derive(Clone, Debug, Default)]
pub struct EnvSpec {
    pub scenario: Option<String>,
    pub map: Option<Map>,
    pub n_robots: Option<usize>,
    pub starts: Option<Vec<[f64; 3]>>,
    pub max_cycles: Option<u32>,
}

/// Swath, metres, that one LiDAR robot covers once per metre driven, for
/// the episode-length estimate: far less than the sensor's reach, since
/// walls hide most of it and every cell needs k viewpoints.
const LIDAR_SWATH: f64 = 3.0;
/// Default episode length over the estimated time the team needs: room
/// for slow starts and standoffs, since an episode that reaches the target
/// ends anyway.
const LENGTH_MARGIN: f64 = 3.0;

/// The default episode length of `world`, in steps: `LENGTH_MARGIN` times
/// an estimate of the time its team needs, the coverable area swept with a
/// swath of 3 m / k (LiDAR) or the robot's diameter / k (footprint) at full
/// speed, shared by the robots, plus twice the time to cross the map (its
/// width plus height) at full speed.
pub fn default_max_cycles(world: &World) -> u32 {
    let cfg = world.config();
    let map = &world.model().map;
    let res = map.resolution();
    let area = world.coverage().n_coverable() as f64 * res * res;
    let k = cfg.k as f64;
    let swath = match cfg.sensor {
        SensorKind::Lidar => LIDAR_SWATH / k,
        SensorKind::Footprint => 2.0 * cfg.robot.radius / k,
    };
    let v = cfg.robot.v_max;
    let seconds =
        area / (world.n_robots() as f64 * swath * v) + 2.0 * (map.width() + map.height()) / v;
    (LENGTH_MARGIN * seconds / cfg.dt)
        .ceil()
        .clamp(1.0, u32::MAX as f64) as u32
}

/// The kind byte of an env snapshot.
const ENV_SNAPSHOT: u8 = 1;

/// A snapshot read and checked, not yet taken by its env.
pub(crate) struct EnvState {
    rng: Rng,
    episodes: u64,
    max_cycles: Option<u32>,
    map_seed: u64,
    model: Arc<MapModel>,
    world: World,
}

#[derive(Clone, Debug)]
pub struct Env {
    /// The scenario that supplies maps; None when the user gave the map.
    scenario: Option<&'static Scenario>,
    cfg: Arc<Config>,
    model: Arc<MapModel>,
    n_robots: usize,
    starts: Option<Vec<[f64; 3]>>,
    zone: Rect,
    rng: Rng,
    cache: EpisodeCache,
    /// The episode length asked for; None for each episode's default.
    max_cycles: Option<u32>,
    /// Resets so far (the first episode is 0).
    episodes: u64,
    /// The seed the current map was built from (procedural scenarios).
    map_seed: u64,
    world: World,
}

impl Env {
    pub fn new(spec: EnvSpec, mut cfg: Config, seed: u64) -> Result<Env> {
        let named = scenario::get(spec.scenario.as_deref().unwrap_or("warehouse"))?;
        let n_robots = match (&spec.starts, spec.n_robots) {
            (Some(s), Some(n)) if s.len() != n => {
                return Err(Error::Start(format!(
                    "n_robots is {n} but {} start poses were given",
                    s.len()
                )))
            }
            (Some(s), _) => s.len(),
            (None, Some(n)) => n,
            (None, None) => named.default_robots,
        };
        if n_robots == 0 || n_robots > MAX_ROBOTS {
            return Err(Error::Start(format!(
                "n_robots must be in [1, {MAX_ROBOTS}], got {n_robots}"
            )));
        }
        cfg.max_cycles = spec.max_cycles.unwrap_or(1);
        cfg.validate()?;
        if cfg.map_size.is_some() && (spec.map.is_some() || !named.procedural) {
            return Err(Error::Config(format!(
                "map_size sizes the random scenario's hall; {} has a fixed map",
                if spec.map.is_some() {
                    "a given map"
                } else {
                    named.name
                }
            )));
        }
        let cfg = Arc::new(cfg);
        let mut rng = Rng::new(seed);
        // A map given with a scenario replaces the scenario's map, and the
        // start zone becomes the whole map.
        // A procedural map is built straight from the seed the first
        // episode draws, not built once for nothing beforehand.
        let mut map_seed = match (&spec.map, named.procedural) {
            (None, true) => rng.clone().next_u64(),
            _ => 0,
        };
        let (scenario, mut model, zone) = match spec.map {
            Some(map) => {
                let zone = Rect {
                    x0: map.origin()[0],
                    y0: map.origin()[1],
                    x1: map.origin()[0] + map.width(),
                    y1: map.origin()[1] + map.height(),
                };
                (None, MapModel::shared(map, &cfg)?, zone)
            }
            None => (
                Some(named),
                scenario_model(named, map_seed, &cfg)?,
                scenario::start_zone(named, cfg.map_size),
            ),
        };
        let source = Source {
            scenario,
            cfg: &cfg,
            n_robots,
            starts: spec.starts.as_deref(),
            zone: &zone,
            max_cycles: spec.max_cycles,
        };
        let mut cache = EpisodeCache::default();
        let world = source.episode(&mut rng, &mut model, &mut map_seed, &mut cache)?;
        Ok(Env {
            max_cycles: spec.max_cycles,
            episodes: 0,
            map_seed,
            cache,
            scenario,
            cfg,
            model,
            n_robots,
            starts: spec.starts,
            zone,
            rng,
            world,
        })
    }

    /// Starts a new episode. With a seed the stream restarts from it, so
    /// `reset(Some(s))` gives the episode of a new env seeded `s`; without
    /// one the stream continues.
    pub fn reset(&mut self, seed: Option<u64>) -> Result<()> {
        if let Some(s) = seed {
            self.rng = Rng::new(s);
        }
        self.episodes += 1;
        let source = Source {
            scenario: self.scenario,
            cfg: &self.cfg,
            n_robots: self.n_robots,
            starts: self.starts.as_deref(),
            zone: &self.zone,
            max_cycles: self.max_cycles,
        };
        self.world = source.episode(
            &mut self.rng,
            &mut self.model,
            &mut self.map_seed,
            &mut self.cache,
        )?;
        Ok(())
    }

    /// What a snapshot of this env must match: its configuration (less the
    /// episode length), team, scenario, given starts and given map.
    pub(crate) fn fingerprint(&self) -> u64 {
        let cfg = Config {
            max_cycles: 0,
            ..(*self.cfg).clone()
        };
        let text = format!(
            "{cfg:?}|{}|{:?}|{:?}",
            self.n_robots,
            self.scenario.map(|s| s.name),
            self.starts
        );
        let mut bytes = text.into_bytes();
        if self.scenario.is_none() {
            let map = &self.model.map;
            bytes.extend_from_slice(map.grid());
            bytes.extend(
                format!(
                    "{}x{}|{}|{:?}",
                    map.rows(),
                    map.cols(),
                    map.resolution(),
                    map.origin()
                )
                .bytes(),
            );
        }
        bytes::fingerprint(&bytes)
    }

    /// The env's whole state as bytes: its random stream, episode counter
    /// and the world, exactly. `restore` on an env built with the same
    /// arguments continues from there step for step.
    pub fn snapshot(&self) -> Vec<u8> {
        let mut w = Writer::new(ENV_SNAPSHOT, self.fingerprint());
        self.write_state(&mut w);
        w.finish()
    }

    /// Takes the state `snapshot` gave; on bad bytes (truncated, another
    /// version, another env's) fails and leaves the env as it was.
    pub fn restore(&mut self, bytes: &[u8]) -> Result<()> {
        let mut r = Reader::new(bytes, ENV_SNAPSHOT, self.fingerprint())?;
        let state = self.read_state(&mut r)?;
        r.done()?;
        self.set_state(state);
        Ok(())
    }

    pub(crate) fn write_state(&self, w: &mut Writer) {
        w.u64(self.rng.state());
        w.u64(self.episodes);
        w.bool(self.max_cycles.is_some());
        w.u32(self.max_cycles.unwrap_or(0));
        w.u64(self.map_seed);
        self.world.write_state(w);
    }

    pub(crate) fn read_state(&self, r: &mut Reader) -> Result<EnvState> {
        let (rng, episodes) = (Rng::new(r.u64()?), r.u64()?);
        let max_cycles = match (r.bool()?, r.u32()?) {
            (true, n) => Some(n),
            (false, _) => None,
        };
        let map_seed = r.u64()?;
        let model = match self.scenario {
            Some(s) if s.procedural && map_seed != self.map_seed => {
                scenario_model(s, map_seed, &self.cfg)?
            }
            _ => self.model.clone(),
        };
        let motions = self.world.motions().clone();
        let world = World::read_state(r, model.clone(), &self.cfg, motions, self.n_robots)?;
        Ok(EnvState {
            rng,
            episodes,
            max_cycles,
            map_seed,
            model,
            world,
        })
    }

    pub(crate) fn set_state(&mut self, s: EnvState) {
        self.rng = s.rng;
        self.episodes = s.episodes;
        self.max_cycles = s.max_cycles;
        if let Some(n) = s.max_cycles {
            Arc::make_mut(&mut self.cfg).max_cycles = n;
        }
        self.map_seed = s.map_seed;
        self.model = s.model;
        self.world = s.world;
    }

    /// Steps random legal actions `steps` times (episodes reset as they
    /// end) and returns steps per second: the engine's own rate.
    pub fn random_play_rate(&mut self, steps: usize, seed: u64) -> Result<f64> {
        let mut rng = Rng::new(seed ^ 0x5eed);
        let mut actions = Vec::with_capacity(self.world.n_robots());
        let mut episode = seed;
        let t = std::time::Instant::now();
        for step in 0..steps {
            if step % 1024 == 0 {
                crate::threads::check_interrupt()?;
            }
            if self.world.done() {
                episode += 1;
                self.reset(Some(episode))?;
            }
            self.world.random_actions(&mut rng, &mut actions);
            self.world.step(&actions)?;
        }
        Ok(steps as f64 / t.elapsed().as_secs_f64())
    }

    /// Sets the episode length of this episode and every later one.
    pub fn set_max_cycles(&mut self, max_cycles: u32) -> Result<()> {
        self.world.set_max_cycles(max_cycles)?;
        self.max_cycles = Some(max_cycles);
        Arc::make_mut(&mut self.cfg).max_cycles = max_cycles;
        Ok(())
    }

    /// How many times the env has been reset since it was built.
    pub fn episodes(&self) -> u64 {
        self.episodes
    }

    pub fn world(&self) -> &World {
        &self.world
    }

    pub fn world_mut(&mut self) -> &mut World {
        &mut self.world
    }

    /// True when every reset builds a new map (a procedural scenario), on
    /// the current rayon pool.
    pub fn builds_maps(&self) -> bool {
        self.scenario.is_some_and(|s| s.procedural)
    }

    pub fn n_robots(&self) -> usize {
        self.n_robots
    }

    pub fn scenario(&self) -> Option<&'static Scenario> {
        self.scenario
    }

    pub fn model(&self) -> &Arc<MapModel> {
        &self.model
    }
}

/// The parts of an env that decide its next episode.
struct Source<'a> {
    scenario: Option<&'static Scenario>,
    cfg: &'a Arc<Config>,
    n_robots: usize,
    starts: Option<&'a [[f64; 3]]>,
    zone: &'a Rect,
    /// The episode length asked for; None for each episode's default.
    max_cycles: Option<u32>,
}

impl Source<'_> {
    /// Draws the next episode's map (procedural scenarios: `model` is
    /// rebuilt unless `map_seed`, the seed it was built from, is the one
    /// drawn) and start poses.
    fn episode(
        &self,
        rng: &mut Rng,
        model: &mut Arc<MapModel>,
        map_seed: &mut u64,
        cache: &mut EpisodeCache,
    ) -> Result<World> {
        if let Some(s) = self.scenario {
            // Every scenario takes its map seed first, so streams line up
            // whether or not the layout is procedural.
            let seed = rng.next_u64();
            if s.procedural && seed != *map_seed {
                *model = scenario_model(s, seed, self.cfg)?;
            }
            *map_seed = seed;
        }
        let starts = match self.starts {
            Some(s) => s.to_vec(),
            None => draw_starts(
                model,
                self.zone,
                self.n_robots,
                rng,
                self.scenario.map_or("the map", |s| s.name),
            )?,
        };
        let mut world = World::with_cache(model.clone(), self.cfg.clone(), &starts, cache)?;
        if self.max_cycles.is_none() {
            world.set_max_cycles(default_max_cycles(&world))?;
        }
        Ok(world)
    }
}

/// The model of scenario `s`'s map drawn with `seed` (fixed layouts ignore
/// it), shared with the live envs that hold the same map.
fn scenario_model(s: &Scenario, seed: u64, cfg: &Config) -> Result<Arc<MapModel>> {
    MapModel::shared(scenario::build_map(s.name, seed, cfg.map_size)?, cfg)
}

/// Uniform start poses inside `zone`: each on a navigable cell, clear of
/// obstacles and apart from the others, heading uniform.
pub fn draw_starts(
    model: &MapModel,
    zone: &Rect,
    n: usize,
    rng: &mut Rng,
    place: &str,
) -> Result<Vec<[f64; 3]>> {
    let mut out: Vec<[f64; 3]> = Vec::with_capacity(n);
    let tight = 2.0 * model.radius + START_GAP;
    for attempt in 0..START_TRIES {
        if out.len() == n {
            break;
        }
        // The first half of the draws keeps robots spread out.
        let min_gap = if attempt < START_TRIES / 2 {
            tight.max(START_SPREAD)
        } else {
            tight
        };
        let (x, y) = (rng.uniform(zone.x0, zone.x1), rng.uniform(zone.y0, zone.y1));
        let theta = rng.uniform(-std::f64::consts::PI, std::f64::consts::PI);
        let Some((r, c)) = model.map.cell_of(x, y) else {
            continue;
        };
        if !model.navigable(r, c) || model.collides(x, y) {
            continue;
        }
        if out.iter().all(|s| (s[0] - x).hypot(s[1] - y) >= min_gap) {
            out.push([x, y, theta]);
        }
    }
    if out.len() < n {
        return Err(Error::Start(format!(
            "could not place {n} robots in the start zone of {place} \
             (x {}..{}, y {}..{}); use fewer robots or give starts=",
            zone.x0, zone.x1, zone.y0, zone.y1
        )));
    }
    Ok(out)
}
