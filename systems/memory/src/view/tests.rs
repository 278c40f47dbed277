use super::*;

fn blank(w: u32, h: u32) -> Raster {
    Raster::new(w, h, [0, 0, 0])
}

fn cam() -> Camera {
    Camera {
        pos: Vec3::zeros(),
        right: Vec3::new(0.0, -1.0, 0.0),
        up: Vec3::z(),
        forward: Vec3::x(),
    }
}

#[test]
fn near_box_hides_far_box_whatever_the_order() {
    for near_first in [true, false] {
        let mut r = blank(64, 64);
        let near = (Pose::at(1.0, 0.0, 0.0), [255, 0, 0]);
        let far = (Pose::at(3.0, 0.0, 0.0), [0, 0, 255]);
        let order = if near_first { [near, far] } else { [far, near] };
        for (p, c) in order {
            r.draw_box(&cam(), &p, &Vec3::new(0.2, 0.2, 0.2), c);
        }
        let centre = r.color[32 * 64 + 32];
        assert_eq!(
            centre,
            shade([255, 0, 0], &-Vec3::x()),
            "near_first={near_first}"
        );
    }
}

#[test]
fn boxes_behind_or_through_the_near_plane_are_clipped() {
    let mut r = blank(32, 32);
    r.draw_box(
        &cam(),
        &Pose::at(-2.0, 0.0, 0.0),
        &Vec3::repeat(0.5),
        [9, 9, 9],
    );
    assert!(r.color.iter().all(|c| *c == [0, 0, 0]));
    // A floor slab under and around the camera: clipped at the near plane, fills the
    // lower half.
    r.draw_box(
        &cam(),
        &Pose::at(0.0, 0.0, -1.0),
        &Vec3::new(20.0, 20.0, 0.05),
        [0, 200, 0],
    );
    assert_ne!(r.color[31 * 32 + 16], [0, 0, 0]);
    assert_eq!(r.color[16], [0, 0, 0]);
}

#[test]
fn big_quads_leave_no_cracks() {
    for k in 0..48 {
        let yaw = k as f32 * 0.131;
        let (s, c) = yaw.sin_cos();
        let (sp, cp) = PITCH_DEG.to_radians().sin_cos();
        let forward = Vec3::new(c * cp, s * cp, -sp);
        let right = Vec3::new(s, -c, 0.0);
        let cam = Camera {
            pos: Vec3::new(0.3 * k as f32, -0.2 * k as f32, 1.37),
            right,
            up: right.cross(&forward),
            forward,
        };
        let mut r = blank(97, 64);
        let floor = Pose::with_yaw(0.0, 0.0, -0.025, 0.1 * k as f32);
        r.draw_box(&cam, &floor, &Vec3::new(30.0, 30.0, 0.025), [0, 200, 0]);
        let lower = &r.color[32 * 97..];
        assert!(lower.iter().all(|c| *c != [0, 0, 0]), "crack at k={k}");
    }
}

#[test]
fn two_row_walk_writes_what_the_row_by_row_walk_writes() {
    // Many overlapping boxes at random poses, some through the near plane, drawn by both
    // walks into their own buffers: colours and depths bit for bit.
    let mut x: u64 = 0x9e37_79b9_7f4a_7c15;
    let mut next = || {
        x ^= x << 13;
        x ^= x >> 7;
        x ^= x << 17;
        (x >> 11) as f32 / (1u64 << 53) as f32
    };
    for (w, h) in [(224, 224), (97, 61), (56, 56), (3, 2)] {
        let mut fast = blank(w, h);
        let mut reference = blank(w, h);
        reference.interleave = false;
        for k in 0..300 {
            let pose = Pose::with_yaw(
                next() * 6.0 - 0.5,
                next() * 6.0 - 3.0,
                next() * 2.0 - 1.0,
                next() * 6.3,
            );
            let half = Vec3::new(next() * 1.5, next() * 1.5, next() * 0.8);
            let c = [(k * 7 % 256) as u8, (k * 31 % 256) as u8, (k % 256) as u8];
            fast.draw_box(&cam(), &pose, &half, c);
            reference.draw_box(&cam(), &pose, &half, c);
        }
        assert_eq!(fast.color, reference.color, "{w}x{h}");
        let bits = |r: &Raster| r.inv_z.iter().map(|z| z.to_bits()).collect::<Vec<_>>();
        assert_eq!(bits(&fast), bits(&reference), "{w}x{h}");
        assert!(fast.color.iter().any(|c| *c != [0, 0, 0]));
    }
}

#[test]
fn projection_centres_the_optical_axis() {
    let c = cam();
    let p = c.to_cam(&Vec3::new(2.0, 0.0, 0.0));
    assert_eq!(p, Vec3::new(0.0, 0.0, 2.0));
    let r = blank(100, 50);
    assert!((r.focal - 50.0).abs() < 1e-3);
}

mod real {
    use super::super::*;
    use crate::fixture;
    use dynaplan_core::state::flags;

    /// The robot in the middle of the kitchen looking along +x (toward the open door).
    /// The robot alone in the middle of room 0, looking along +x.
    fn open_view() -> (std::sync::Arc<EpisodeStatic>, SimState, Camera) {
        let (es, st) = fixture::episode();
        let st = fixture::stage(&es, &st);
        let cam = Camera::head(&es, &st);
        (es, st, cam)
    }

    fn centre(img: &RgbImage) -> Rgb {
        img.get(img.width / 2, img.height / 2)
    }

    fn put_ahead(st: &mut SimState, cam: &Camera, o: ObjId, dist: f32) {
        let p = cam.pos + cam.forward * dist;
        st.objs[o as usize].pose = Pose::at(p.x, p.y, p.z);
    }

    fn colours(es: &EpisodeStatic, st: &SimState, o: ObjId) -> Vec<Rgb> {
        face_colours(
            style::fill_rgb(es, st, o, true),
            &UnitQuaternion::identity(),
        )
    }

    #[test]
    fn camera_sits_on_the_head_and_pitches_down() {
        let (es, st, cam) = open_view();
        assert!((cam.pos.z - es.robot.camera.z).abs() < 1e-6);
        assert!((cam.pos.x - (st.robot.x + es.robot.camera.x)).abs() < 1e-5);
        assert!(cam.forward.z < -0.3 && cam.forward.z > -0.4);
        assert!(cam.up.z > 0.9 && cam.right.y < -0.99);
    }

    #[test]
    fn object_straight_ahead_fills_the_centre() {
        let (es, mut st, cam) = open_view();
        let o = fixture::movable(&es);
        put_ahead(&mut st, &cam, o, 0.6);
        for (w, h) in [(224, 224), (56, 56), (97, 61)] {
            let c = centre(&egocentric_image(&es, &st, w, h));
            assert!(colours(&es, &st, o).contains(&c), "{w}x{h}: {c:?}");
        }
    }

    #[test]
    fn depth_test_hides_the_far_object_in_either_draw_order() {
        let (es, st, cam) = open_view();
        // The cabinet (a fixture) is drawn before the movable; the z-buffer, not the
        // order, decides.
        let cabinet = fixture::synset(&es, "cabinet.n.01");
        let o = fixture::movable(&es);
        assert!(cabinet < o);
        let (cab_c, obj_c) = (colours(&es, &st, cabinet), colours(&es, &st, o));
        assert!(cab_c.iter().all(|c| !obj_c.contains(c)));

        let mut near_fixture = st.clone();
        put_ahead(&mut near_fixture, &cam, cabinet, 1.0);
        put_ahead(&mut near_fixture, &cam, o, 2.0);
        let c = centre(&egocentric_image(&es, &near_fixture, 224, 224));
        assert!(cab_c.contains(&c), "{c:?}");

        let mut near_movable = st.clone();
        put_ahead(&mut near_movable, &cam, o, 0.6);
        put_ahead(&mut near_movable, &cam, cabinet, 1.6);
        let c = centre(&egocentric_image(&es, &near_movable, 224, 224));
        assert!(obj_c.contains(&c), "{c:?}");
    }

    #[test]
    fn every_size_from_56_to_224_encodes() {
        let (es, st) = fixture::episode();
        for (w, h) in [(56, 56), (57, 223), (128, 96), (224, 224), (224, 56)] {
            let bytes = egocentric_png(&es, &st, w, h);
            let (dw, dh, px) = fixture::decode(&bytes);
            assert_eq!((dw, dh), (w, h));
            assert_eq!(px, egocentric_image(&es, &st, w, h).data);
            assert_eq!(bytes, egocentric_png(&es, &st.clone(), w, h));
        }
    }

    #[test]
    fn opening_and_switching_on_change_what_the_camera_sees() {
        let (es, st, cam) = open_view();
        for (synset, flag) in [
            ("electric_refrigerator.n.01", flags::OPEN),
            ("stove.n.01", flags::TOGGLED_ON),
        ] {
            let o = fixture::synset(&es, synset);
            let mut st = st.clone();
            put_ahead(&mut st, &cam, o, 1.2);
            let before = egocentric_image(&es, &st, 224, 224);
            assert!(colours(&es, &st, o).contains(&centre(&before)), "{synset}");
            let mut after = st.clone();
            after.st_mut(o).set(flag, true);
            let img = egocentric_image(&es, &after, 224, 224);
            assert!(colours(&es, &after, o).contains(&centre(&img)), "{synset}");
            assert_ne!(centre(&img), centre(&before));
            assert_ne!(
                egocentric_png(&es, &after, 224, 224),
                egocentric_png(&es, &st, 224, 224)
            );
        }
    }

    #[test]
    fn objects_shut_in_a_closed_container_are_not_drawn() {
        let (es, st, cam) = open_view();
        let fridge = fixture::synset(&es, "electric_refrigerator.n.01");
        let o = fixture::movable(&es);
        let mut st = st.clone();
        put_ahead(&mut st, &cam, fridge, 1.2);
        let cavity = st.geom(&es, fridge).interior.expect("cavity");
        let c = cavity.center();
        let h = es.objs[o as usize].half;
        st.objs[o as usize].pose = Pose::at(c.x, c.y, cavity.min.z + h.z + 0.005);
        assert!(st.inside(&es, o, fridge));
        let mut empty = st.clone();
        empty.objs[o as usize].pose.pos.z = -10.0;
        assert!(in_closed_container(&es, &st, o));
        assert_eq!(
            egocentric_image(&es, &st, 224, 224),
            egocentric_image(&es, &empty, 224, 224),
            "what is shut in the fridge leaves no trace"
        );
        st.st_mut(fridge).set(flags::OPEN, true);
        assert!(!in_closed_container(&es, &st, o));
    }

    #[test]
    fn moving_or_turning_changes_the_view() {
        let (es, st) = fixture::episode();
        let base = egocentric_png(&es, &st, 112, 112);
        let mut moved = st.clone();
        moved.robot.x += 0.3;
        let mut turned = st.clone();
        turned.robot.yaw += 0.5;
        let a = egocentric_png(&es, &moved, 112, 112);
        let b = egocentric_png(&es, &turned, 112, 112);
        assert!(base != a && base != b && a != b);
    }
}
