use super::canvas::cover;
use super::colour_bar::ticks;
use super::*;

fn layout() -> PictureLayout {
    PictureLayout {
        width: 600,
        views: vec![View::oblique()],
        title: "a tet".into(),
        colour_bar: ColourBar { quantity: "displacement |u|".into(), unit: "m".into(), si_prefix: true },
    }
}

fn tet() -> (Vec<Vector3<f64>>, Vec<[usize; 3]>) {
    let p = vec![Vector3::zeros(), Vector3::x(), Vector3::y(), Vector3::z()];
    (p, vec![[1, 2, 3], [0, 3, 2], [0, 1, 3], [0, 2, 1]])
}

/// A right triangle over the lower left half of a 4 × 4 square covers the pixels whose
/// centres lie inside it, the diagonal's centres going to it or to its mirror image, one
/// of the two.
#[test]
fn a_triangle_covers_the_pixels_whose_centres_it_holds() {
    let mut hit = vec![0; 64];
    cover(8, 8, 0..8, [[0.0, 0.0, 0.0], [0.0, 4.0, 0.0], [4.0, 4.0, 0.0]], |i, b| {
        hit[i] += 1;
        assert!(b.iter().all(|&w| (0.0..=1.0).contains(&w)) && (b.iter().sum::<f64>() - 1.0).abs() < 1e-12);
    });
    let inside: Vec<(usize, usize)> = (0..64).filter(|&i| hit[i] > 0).map(|i| (i % 8, i / 8)).collect();
    // Strictly below the diagonal y = x: x < y; on it (x = y) the rule decides.
    let below: Vec<(usize, usize)> = (0..4).flat_map(|y| (0..y).map(move |x| (x, y))).collect();
    assert!(below.iter().all(|p| inside.contains(p)), "{inside:?}");
    assert!(inside.iter().all(|&(x, y)| x <= y && y < 4), "{inside:?}");
    let mut mirror = vec![0; 64];
    cover(8, 8, 0..8, [[0.0, 0.0, 0.0], [4.0, 4.0, 0.0], [4.0, 0.0, 0.0]], |i, _| mirror[i] += 1);
    // Together the two tile the square exactly once.
    for i in 0..64 {
        let in_square = i % 8 < 4 && i / 8 < 4;
        assert_eq!(hit[i] + mirror[i], usize::from(in_square), "pixel {i}");
    }
    // Degenerate and non-finite triangles draw nothing.
    cover(8, 8, 0..8, [[0.0, 0.0, 0.0], [2.0, 2.0, 0.0], [4.0, 4.0, 0.0]], |_, _| panic!("no area"));
    cover(8, 8, 0..8, [[0.0, 0.0, 0.0], [f64::NAN, 2.0, 0.0], [4.0, 0.0, 0.0]], |_, _| panic!("NaN"));
}

/// A triangle drawn band by band (as the canvas draws, rows in parallel) visits the same
/// pixels with the same weights as drawn over the whole buffer at once.
#[test]
fn a_triangle_drawn_in_bands_covers_what_it_covers_whole() {
    let tri = [[0.3, 0.7, 0.0], [13.2, 5.1, 0.0], [4.4, 15.9, 0.0]];
    let mut whole = Vec::new();
    cover(16, 16, 0..16, tri, |i, b| whole.push((i, b)));
    let mut banded = Vec::new();
    for rows in [0..3, 3..4, 4..11, 11..16] {
        cover(16, 16, rows.clone(), tri, |i, b| {
            assert!(rows.contains(&(i / 16)), "pixel {i} outside rows {rows:?}");
            banded.push((i, b));
        });
    }
    assert!(whole.len() > 50);
    assert_eq!(banded, whole);
    // Rows past the buffer or none at all draw nothing.
    cover(16, 16, 16..20, tri, |_, _| panic!("no rows"));
    cover(16, 16, 5..5, tri, |_, _| panic!("no rows"));
}

/// The channel rounding is `f64::round`'s on every value a channel takes, the halves and
/// their neighbours included.
#[test]
fn channel_rounding_is_round_half_away_from_zero() {
    for k in 0..=2550 {
        let x = k as f64 / 10.0;
        for v in [x, x.next_up(), x.next_down().max(0.0), x + 0.5, (x + 0.5).next_down()] {
            if v <= 255.0 {
                assert_eq!(super::channel(v), v.round() as u8, "{v}");
            }
        }
    }
    assert_eq!(super::channel(0.499_999_999_999_999_94), 0);
    assert_eq!(super::channel(f64::NAN), f64::NAN.round() as u8);
}

/// Two squares facing the camera, one behind the other and larger, drawn in both orders:
/// the nearer one's colour (the smaller value's) wins where they overlap.
#[test]
fn the_depth_buffer_keeps_the_nearer_face() {
    let square = |h: f64, y: f64| {
        [Vector3::new(-h, y, -h), Vector3::new(h, y, -h), Vector3::new(h, y, h), Vector3::new(-h, y, h)]
    };
    // Looking along +y: the square at y = 0 is nearer than that at y = 1.
    let mut p: Vec<Vector3<f64>> = square(0.5, 0.0).to_vec();
    p.extend(square(1.0, 1.0));
    let near = [[0, 1, 2], [0, 2, 3]];
    let far = [[4, 5, 6], [4, 6, 7]];
    let values = [0.0, 0.0, 0.0, 0.0, 1.0, 1.0, 1.0, 1.0];
    let mut layout = layout();
    layout.views = vec![View::front()];
    let mut centres = Vec::new();
    for faces in [[near, far].concat(), [far, near].concat()] {
        let s = Surface { deformed: &p, rest: None, faces: &faces, values: &values };
        let pic = draw_surface(&s, &layout).unwrap();
        let [left, top, right, bottom] = pic.colour_bar;
        let (w, h) = (pic.image.width(), pic.image.height());
        // The middle of the drawing area (left of the colour bar's column).
        let (cx, cy) = ((w - (w - left + 24)) / 2 + 10, (h + 46) / 2);
        let c = pic.image.pixel(cx, cy).unwrap();
        // Shaded viridis(0) is dark blue-violet, shaded viridis(1) yellow.
        assert!(c[2] > c[1] && c[0] < 120, "the far face shows through at the centre: {c:?}");
        assert!(top < bottom && left < right);
        centres.push(c);
    }
    assert_eq!(centres[0], centres[1], "the result depends on the drawing order");
}

/// The bar's top row has the colour of the largest value, its bottom row that of the
/// smallest: the ends of the map.
#[test]
fn the_colour_bar_spans_the_map() {
    let (p, faces) = tet();
    let values = [2.0, -1.0, 0.5, 7.0];
    let pic =
        draw_surface(&Surface { deformed: &p, rest: Some(&p), faces: &faces, values: &values }, &layout()).unwrap();
    let [left, top, right, bottom] = pic.colour_bar;
    assert_eq!(pic.range, (-1.0, 7.0));
    for x in [left, (left + right) / 2, right] {
        assert_eq!(pic.image.pixel(x, top), Some(viridis(1.0)));
        assert_eq!(pic.image.pixel(x, bottom), Some(viridis(0.0)));
    }
    assert_eq!(viridis(0.0), [0x44, 0x01, 0x54]);
    assert_eq!(viridis(1.0), [0xfd, 0xe7, 0x25]);
    // Ticks from −1 to 7 (no prefix: the values are of order 1 m) and the quantity's label.
    let texts: Vec<&str> = pic.labels.iter().map(|l| l.text.as_str()).collect();
    assert!(texts.contains(&"displacement |u| [m]"), "{texts:?}");
    assert!(texts.contains(&"0") && texts.contains(&"6") && texts.contains(&"a tet"), "{texts:?}");
}

/// The same surface gives the same image and PNG bytes; another value gives another image.
#[test]
fn pictures_are_deterministic() {
    let (p, faces) = tet();
    let deformed: Vec<Vector3<f64>> = p.iter().map(|q| q + 0.1 * q.z * Vector3::x()).collect();
    let values = [0.0, 1.0, 2.0, 3.0];
    let mut layout = layout();
    layout.views = vec![View::oblique(), View::front(), View::top()];
    let s = Surface { deformed: &deformed, rest: Some(&p), faces: &faces, values: &values };
    let png = |pic: &Picture| {
        let mut bytes = Vec::new();
        pic.image.write_png(&mut bytes).unwrap();
        bytes
    };
    let (a, b) = (draw_surface(&s, &layout).unwrap(), draw_surface(&s, &layout).unwrap());
    assert_eq!(png(&a), png(&b));
    assert!(png(&a).starts_with(b"\x89PNG"));
    let other = [3.0, 1.0, 2.0, 0.0];
    let c = draw_surface(&Surface { values: &other, ..s }, &layout).unwrap();
    assert_ne!(a.image, c.image);
    // Three captions, a title, the quantity and its ticks.
    assert!(a.labels.iter().any(|l| l.text == "top (x-y)"));
    // The rest shape's faint fill shows beside the deformed one.
    assert!(a.image.pixels().chunks(3).any(|c| c == super::REST_FILL));
}

#[test]
fn mismatched_input_is_refused() {
    let (p, faces) = tet();
    let l = layout();
    let s = Surface { deformed: &p, rest: None, faces: &faces, values: &[0.0; 4] };
    assert!(matches!(
        draw_surface(&Surface { values: &[0.0; 3], ..s }, &l),
        Err(RasterError::ValueCount { values: 3, vertices: 4 })
    ));
    assert!(matches!(draw_surface(&Surface { rest: Some(&p[..2]), ..s }, &l), Err(RasterError::RestCount { .. })));
    assert!(matches!(
        draw_surface(&Surface { faces: &[[0, 1, 9]], ..s }, &l),
        Err(RasterError::MissingVertex { face: 0, .. })
    ));
    let nan = vec![Vector3::repeat(f64::NAN); 4];
    assert_eq!(draw_surface(&Surface { deformed: &nan, ..s }, &l), Err(RasterError::NothingToFrame));
    assert!(matches!(draw_surface(&s, &PictureLayout { width: 10, ..l.clone() }), Err(RasterError::Size { .. })));
    assert!(matches!(draw_surface(&s, &PictureLayout { views: vec![], ..l }), Err(RasterError::Size { .. })));
}

#[test]
fn tick_labels_are_round() {
    let t = |lo, hi, e| ticks(lo, hi, e).into_iter().map(|t| t.1).collect::<Vec<_>>();
    assert_eq!(t(0.0, 1.0, false), ["0", "0.2", "0.4", "0.6", "0.8", "1.0"]);
    assert_eq!(t(-1.0, 7.0, false), ["0", "2", "4", "6"]);
    assert_eq!(t(0.0, 3.0e-5, true), ["0", "5.0e-6", "1.0e-5", "1.5e-5", "2.0e-5", "2.5e-5", "3.0e-5"]);
    assert!(t(1.0, 1.0, false).is_empty());
}

/// Pressures (negative) and displacements (millimetres) get a prefix.
#[test]
fn units_take_a_prefix() {
    let bar = ColourBar { quantity: "q".into(), unit: "Pa".into(), si_prefix: true };
    assert_eq!(bar.display_unit((-2.5e6, 1e5)), (1e-6, "MPa".to_string()));
    let bar = ColourBar { unit: "m".into(), ..bar };
    assert_eq!(bar.display_unit((0.0, 0.012)).1, "mm");
    assert_eq!(bar.display_unit((0.0, 0.0)), (1.0, "m".to_string()));
    let bar = ColourBar { si_prefix: false, ..bar };
    assert_eq!(bar.display_unit((0.0, 0.012)).1, "m");
}
