//! Phase reports and the simulated schedule: a reported build makes the
//! same tree as a plain one, its task list is the one the build ran, a
//! schedule profile makes the tree of the build it plans for, and the
//! simulation replays the profile's tasks under the pool's rules.

use std::time::Duration;

use kdray::build::schedule::{simulate, ScheduleModel};
use kdray::build::{BuildConfig, BuildReport, Builder, PhaseKind};
use kdray::{generate, KdTree, Mesh};

fn no_overhead() -> ScheduleModel {
    ScheduleModel {
        dispatch: Duration::ZERO,
        handoff: Duration::ZERO,
        slowdown: 1.0,
    }
}

/// Every task's parent offered it and the pool took it; every region has a
/// task; times lie in the task phase; the tasks made the tree's references
/// and all but its top nodes.
fn check_tasks(what: &str, r: &BuildReport) {
    let phase = r.task_phase();
    assert!(
        phase <= r.total,
        "{what}: the task phase outlasts the build"
    );
    let ids: Vec<u32> = r.tasks.iter().map(|t| t.id).collect();
    assert!(ids.windows(2).all(|w| w[0] < w[1]), "{what}: ids {ids:?}");
    for j in 0..r.regions as u32 {
        let t = r.tasks.iter().find(|t| t.id == j);
        assert!(
            t.is_some_and(|t| t.parent.is_none() && t.region == j),
            "{what}: region {j}"
        );
    }
    for t in &r.tasks {
        assert!(
            t.start <= t.end && t.end <= phase,
            "{what}: task {} times",
            t.id
        );
        assert!(
            (t.worker as usize) < r.threads,
            "{what}: task {} worker",
            t.id
        );
        assert!(t.visits >= t.refs as u64 && t.big_visits <= t.visits);
        assert!(t.offers.windows(2).all(|w| w[0].at <= w[1].at));
        if let Some(p) = t.parent {
            let parent = r.tasks.iter().find(|q| q.id == p).expect("the parent ran");
            assert!(
                parent.offers.iter().any(|o| o.child == t.id && o.taken),
                "{what}: task {} not offered by {p}",
                t.id
            );
            assert!(t.region == parent.region);
        }
        for o in t.offers.iter().filter(|o| o.taken) {
            assert!(
                ids.contains(&o.child),
                "{what}: offered {} never ran",
                o.child
            );
        }
    }
    let nodes: usize = r.tasks.iter().map(|t| t.nodes).sum();
    let refs: usize = r.tasks.iter().map(|t| t.leaf_refs).sum();
    assert_eq!(refs, r.tree_refs, "{what}: leaf references");
    assert_eq!(
        nodes + r.regions - 1,
        r.tree_nodes,
        "{what}: nodes (top levels aside)"
    );
}

fn reported(builder: &Builder, mesh: &Mesh) -> (KdTree, BuildReport) {
    let mut tree = KdTree::empty();
    builder.rebuild(mesh, &mut tree).unwrap();
    let report = builder.rebuild_reported(mesh, &mut tree).unwrap();
    (tree, report)
}

#[test]
fn a_reported_build_is_the_plain_build() {
    let mesh = generate::icosphere(6);
    for threads in [1, 2, 3] {
        let config = BuildConfig::default().with_threads(threads);
        let plain = Builder::new(config.clone()).build(&mesh).unwrap();
        let (tree, r) = reported(&Builder::new(config), &mesh);
        let what = format!("{threads} threads");
        assert!(tree == plain, "{what}: the report changed the tree");
        assert_eq!((r.threads, r.planned_threads), (threads, threads));
        assert_eq!(r.regions, threads);
        assert_eq!(r.prims, mesh.len());
        let names: Vec<&str> = r.phases.iter().map(|p| p.name).collect();
        let want: &[&str] = if threads == 1 {
            &["triangles", "bounds", "build", "copy"]
        } else {
            &[
                "triangles",
                "bounds",
                "prepare",
                "cluster",
                "plan",
                "subtrees",
                "merge",
            ]
        };
        assert_eq!(names, want, "{what}");
        let phases: Duration = r.phases.iter().map(|p| p.time).sum();
        assert!(phases <= r.total, "{what}");
        check_tasks(&what, &r);
        assert_eq!(r.idle_per_worker().len(), threads);
        assert!(r.bytes_per_prim() > 100.0, "{what}: {}", r.bytes_per_prim());
    }
}

#[test]
fn a_schedule_profile_builds_the_planned_tree_on_one_worker() {
    let mesh = generate::icosphere(6);
    for threads in [2, 4, 8] {
        let config = BuildConfig::default();
        let planned = Builder::new(config.clone().with_threads(threads))
            .build(&mesh)
            .unwrap();
        let (tree, p) = reported(&Builder::schedule_profiler(config, threads).unwrap(), &mesh);
        let what = format!("profile for {threads}");
        assert!(tree == planned, "{what}: not the {threads}-thread tree");
        assert_eq!(
            (p.threads, p.planned_threads, p.regions),
            (1, threads, threads)
        );
        assert_eq!(
            p.task_pool_capacity, 256,
            "the config's capacity is reported"
        );
        assert!(p.tasks.iter().all(|t| t.worker == 0));
        assert!(
            p.tasks.iter().flat_map(|t| &t.offers).all(|o| o.taken),
            "{what}: the profile's pool refuses nothing"
        );
        check_tasks(&what, &p);
    }
    assert!(Builder::schedule_profiler(BuildConfig::default(), 0).is_err());
    assert!(Builder::schedule_profiler(BuildConfig::default(), 5000).is_err());
}

#[test]
fn the_simulation_replays_the_profile() {
    let mesh = generate::icosphere(6);
    let (_, p) = reported(
        &Builder::schedule_profiler(BuildConfig::default(), 4).unwrap(),
        &mesh,
    );
    let model = no_overhead();
    let work: Duration = p.tasks.iter().map(|t| t.duration()).sum();
    // One worker runs every task in turn: the work, no idle time; and every
    // phase at its measured time.
    let one = simulate(&p, 1, &model).unwrap();
    assert_eq!(
        (one.tasks, one.work, one.idle),
        (work, work, Duration::ZERO)
    );
    assert_eq!(
        one.serial + one.data_parallel,
        p.time_of(PhaseKind::Serial) + p.time_of(PhaseKind::DataParallel)
    );
    assert_eq!(one.tasks_run, p.tasks.len());
    // More workers: no slower than one (a worker idles only while the pool
    // is empty), no faster than the work shared out or the longest task.
    let longest = p.tasks.iter().map(|t| t.duration()).max().unwrap();
    for t in [2, 4, 8, 64] {
        let r = simulate(&p, t, &model).unwrap();
        assert!(r.tasks <= work, "{t} workers slower than one");
        assert!(r.tasks >= longest && r.tasks * t as u32 >= work);
        assert_eq!(r.work, work);
        assert_eq!(r.refused, 0, "256 entries hold a 4-region frame's offers");
    }
    // A one-entry pool refuses offers: the offering workers build them, and
    // the work stays.
    let mut tight = p.clone();
    tight.task_pool_capacity = 1;
    let r = simulate(&tight, 4, &model).unwrap();
    assert!(r.refused > 0);
    assert_eq!(r.work, work);
    assert!(r.tasks_run < p.tasks.len());
    assert!(r.tasks >= longest && r.tasks <= work);
    // Alone, a refused offer costs nothing.
    assert_eq!(simulate(&tight, 1, &model).unwrap().tasks, work);
}
