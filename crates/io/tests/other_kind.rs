//! Every reader handed a text file of another kind (prose, a scene, a CSV table) names
//! the file and line and quotes at most one shortened word of it, never the whole line.

use std::path::Path;

/// A first line that would flood a message if echoed: long, many words, and a word that
/// is itself longer than any quote should be.
fn prose() -> String {
    format!("This file is prose {} and goes on for a while, with words and numbers 1 2 3\nmore\n", "x".repeat(200))
}

/// The messages of every reader for `text`, named by reader.
fn messages(text: &str) -> Vec<(&'static str, String)> {
    let p = |name: &str| Path::new(name).to_path_buf();
    let err = |r: Result<(), tetfem_io::IoError>| r.expect_err("a file of another kind is refused").to_string();
    vec![
        ("gmsh", err(tetfem_io::parse_gmsh(text.as_bytes(), &p("f.msh")).map(drop))),
        ("medit", err(tetfem_io::parse_medit(text, &p("f.mesh")).map(drop))),
        ("stl", err(tetfem_io::parse_stl(text.as_bytes(), &p("f.stl")).map(drop))),
        ("tetgen", err(tetfem_io::parse_tetgen(text, &p("f.node"), text, &p("f.ele")).map(drop))),
        ("faces", err(tetfem_io::parse_tetgen_faces(text, &p("f.face"), 1).map(drop))),
        ("voxel", err(tetfem_io::parse_voxel_file(text, &p("f.txt")).map(drop))),
        ("vtu", err(tetfem_io::parse_vtu(text, &p("f.vtu")).map(drop))),
    ]
}

#[test]
fn files_of_another_kind_get_the_line_and_one_word() {
    let csv = "node,x,y,z\n0,0.0,0.0,0.0\n";
    for text in [prose(), csv.to_string(), "[mesh]\nbox = { vertices = [4, 2, 2], spacing = 0.1 }\n".to_string()] {
        let first = text.lines().next().unwrap();
        for (reader, message) in messages(&text) {
            // A binary STL reader names the byte it stopped at instead.
            let located = [" line 1: ", " line 2: ", " byte "].iter().any(|at| message.contains(at));
            assert!(located, "{reader}: {message}");
            // What was found quotes at most 40 characters and an ellipsis.
            let found = message.rsplit_once("found ").map_or("", |(_, f)| f);
            let quoted: Vec<&str> = found.split('`').skip(1).step_by(2).collect();
            for q in &quoted {
                assert!(q.chars().count() <= 41, "{reader} quotes {} characters: {message}", q.chars().count());
                assert!(!q.contains(char::is_whitespace), "{reader} quotes more than a word: {message}");
            }
            if first.len() > 40 {
                assert!(!message.contains(&first[..41]), "{reader} echoes the line: {message}");
            }
            assert!(message.len() < 300, "{reader}: {} characters: {message}", message.len());
        }
    }
}
