//! OBJ + MTL loading through tobj: several objects and materials per file,
//! polygons triangulated, texture paths relative to their MTL file.
//!
//! Problems with the files an OBJ refers to are warnings, not errors: a
//! missing or malformed MTL file leaves its materials out (the triangles get
//! the default material), a missing or unreadable texture leaves its
//! material untextured. A malformed OBJ itself is an [`Error::Parse`] with
//! the file and, where it can be found, the line.
//!
//! ```
//! let dir = std::env::temp_dir().join("kdray-obj-doc");
//! std::fs::create_dir_all(&dir).unwrap();
//! let obj = dir.join("quad.obj");
//! std::fs::write(&obj, "mtllib missing.mtl\nv 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nf 1 2 3 4\n").unwrap();
//! let loaded = kdray::scene::obj::load_scene(&obj)?;
//! assert_eq!(loaded.scene.mesh().len(), 2); // the quad, triangulated
//! assert!(loaded.warnings[0].to_string().contains("missing.mtl"));
//! # Ok::<(), kdray::Error>(())
//! ```

use std::borrow::Cow;
use std::cell::RefCell;
use std::collections::HashMap;
use std::fmt;
use std::io::{BufRead, Read};
use std::path::{Path, PathBuf};

use glam::{Vec2, Vec3};

use super::{derive_normals, Material, Scene, SceneParts, Texture, DEFAULT_CREASE_DEGREES};
use crate::{Error, Mesh};

/// Something wrong with a file that an OBJ refers to, which loading worked
/// around.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Warning {
    /// The file it is about.
    pub path: PathBuf,
    /// What went wrong, and what loading did instead.
    pub message: String,
}

impl fmt::Display for Warning {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}: {}", self.path.display(), self.message)
    }
}

/// A loaded scene and the warnings met on the way.
#[derive(Clone, Debug)]
pub struct LoadedScene {
    /// The scene (no lights: an OBJ has none).
    pub scene: Scene,
    /// Missing or malformed MTL files and textures.
    pub warnings: Vec<Warning>,
}

/// Load every object of an OBJ file into one mesh (polygons triangulated,
/// materials ignored).
pub fn load_mesh(path: impl AsRef<Path>) -> Result<Mesh, Error> {
    let path = path.as_ref();
    let obj = read_obj(path, false)?;
    let (positions, triangles) = gather_geometry(&obj.models);
    Mesh::new(positions, triangles)
}

/// Load an OBJ file with its materials and textures into a [`Scene`]:
/// per-triangle materials, the file's normals or smooth derived ones
/// ([`derive_normals`]), texture coordinates, and the diffuse textures of
/// the materials that textured triangles use.
pub fn load_scene(path: impl AsRef<Path>) -> Result<LoadedScene, Error> {
    let path = path.as_ref();
    let obj = read_obj(path, true)?;
    let mut warnings = obj.warnings;
    let (positions, triangles) = gather_geometry(&obj.models);
    let mesh = Mesh::new(positions, triangles)?;

    // Materials; the default one last, for triangles without a material.
    let mut materials: Vec<Material> = obj
        .materials
        .iter()
        .map(|(m, _)| convert_material(m))
        .collect();
    let default_material = materials.len() as u32;
    materials.push(Material::default());

    // Per-triangle materials, texture coordinates and file normals.
    let n = mesh.len();
    let mut triangle_materials = Vec::with_capacity(n);
    let mut uvs = vec![[Vec2::NAN; 3]; n];
    let mut file_normals: Vec<Option<[Vec3; 3]>> = vec![None; n];
    let mut any_uv = false;
    let mut textured_use = vec![false; materials.len()];
    let mut tri = 0;
    for model in &obj.models {
        let m = &model.mesh;
        let material = m
            .material_id
            .filter(|&id| id < obj.materials.len())
            .map_or(default_material, |id| id as u32);
        let has_uv = !m.texcoords.is_empty() && m.texcoord_indices.len() == m.indices.len();
        let has_normals = !m.normals.is_empty() && m.normal_indices.len() == m.indices.len();
        for corner in (0..m.indices.len() / 3).map(|k| 3 * k) {
            triangle_materials.push(material);
            // Only faces that give the data for every corner (tobj fills
            // gaps with a neighbour's); all of them if the counts disagree.
            let given = obj
                .corners
                .get(tri)
                .copied()
                .filter(|_| obj.corners.len() == n);
            let given = given.unwrap_or(CornerData {
                uv: true,
                normal: true,
            });
            if has_uv && given.uv {
                uvs[tri] = std::array::from_fn(|j| {
                    let t = m.texcoord_indices[corner + j] as usize;
                    Vec2::new(m.texcoords[2 * t], m.texcoords[2 * t + 1])
                });
                any_uv = true;
                textured_use[material as usize] = true;
            }
            if has_normals && given.normal {
                file_normals[tri] = Some(std::array::from_fn(|j| {
                    let t = m.normal_indices[corner + j] as usize;
                    Vec3::new(m.normals[3 * t], m.normals[3 * t + 1], m.normals[3 * t + 2])
                }));
            }
            tri += 1;
        }
    }

    // The file's normals where it has them (and they are usable), derived
    // ones elsewhere.
    let usable = |c: &[Vec3; 3]| c.iter().all(|n| n.is_finite() && *n != Vec3::ZERO);
    let normals = if file_normals.iter().all(|c| c.is_some_and(|c| usable(&c))) {
        file_normals.into_iter().flatten().collect()
    } else {
        let mut derived = derive_normals(&mesh, DEFAULT_CREASE_DEGREES);
        for (d, f) in derived.iter_mut().zip(file_normals) {
            if let Some(f) = f.filter(usable) {
                *d = f;
            }
        }
        derived
    };

    // Textures: only those of materials that textured triangles use.
    let mut textures = Vec::new();
    let mut loaded: HashMap<PathBuf, Option<usize>> = HashMap::new();
    for (i, (source, dir)) in obj.materials.iter().enumerate() {
        let Some(name) = &source.diffuse_texture else {
            continue;
        };
        if !textured_use[i] {
            continue;
        }
        let file = dir.join(texture_file(name));
        let slot = loaded
            .entry(file.clone())
            .or_insert_with(|| match load_texture(&file) {
                Ok(texture) => {
                    textures.push(texture);
                    Some(textures.len() - 1)
                }
                Err(e) => {
                    warnings.push(Warning {
                        path: file.clone(),
                        message: format!("{}; material {} is untextured", cause(&e), source.name),
                    });
                    None
                }
            });
        materials[i].diffuse_texture = *slot;
    }

    let scene = Scene::from_parts(SceneParts {
        mesh,
        materials,
        triangle_materials,
        normals: Some(normals),
        uvs: any_uv.then_some(uvs),
        textures,
        lights: Vec::new(),
    })?;
    Ok(LoadedScene { scene, warnings })
}

/// What an error says without the path (the warning names the file).
fn cause(e: &Error) -> String {
    match e {
        Error::Io { source, .. } => source.to_string(),
        Error::Parse { message, .. } => message.clone(),
        other => other.to_string(),
    }
}

#[cfg(feature = "render")]
fn load_texture(path: &Path) -> Result<Texture, Error> {
    Texture::load(path)
}

#[cfg(not(feature = "render"))]
fn load_texture(path: &Path) -> Result<Texture, Error> {
    Err(Error::Parse {
        path: path.to_path_buf(),
        line: None,
        message: "textures need kdray's `render` feature".to_owned(),
    })
}

/// The file of a `map_Kd` value: options such as `-s 1 1 1` come before
/// it, so then it is the last word.
fn texture_file(value: &str) -> &str {
    let value = value.trim();
    if value.starts_with('-') {
        value.split_whitespace().last().unwrap_or(value)
    } else {
        value
    }
}

/// A material from its MTL entry. `illum` 3 to 7 (the models with ray
/// traced reflection) make it a mirror with `Ks` as the reflectivity.
fn convert_material(m: &tobj::Material) -> Material {
    let default = Material::default();
    let specular = m.specular.map_or(Vec3::ZERO, Vec3::from);
    let reflective = matches!(m.illumination_model, Some(3..=7));
    Material {
        name: m.name.clone(),
        diffuse: m.diffuse.map_or(default.diffuse, Vec3::from),
        specular,
        shininess: m.shininess.unwrap_or(default.shininess).max(1.0),
        reflectivity: if reflective { specular } else { Vec3::ZERO },
        diffuse_texture: None,
    }
}

/// The models of an OBJ file, with their materials and the folders of the
/// MTL files they came from.
struct ObjFile {
    models: Vec<tobj::Model>,
    materials: Vec<(tobj::Material, PathBuf)>,
    warnings: Vec<Warning>,
    /// Per triangle, in the models' order: whether every corner of its face
    /// gave a texture coordinate and a normal index.
    corners: Vec<CornerData>,
}

/// Read and parse an OBJ file (and its MTL files when `with_materials`).
// The options are set field by field: tobj features add fields to them.
#[allow(clippy::field_reassign_with_default)]
fn read_obj(path: &Path, with_materials: bool) -> Result<ObjFile, Error> {
    let bytes = std::fs::read(path).map_err(|source| Error::Io {
        path: path.to_path_buf(),
        source,
    })?;
    let corners = check_faces(path, &bytes)?;
    let dir = path.parent().unwrap_or(Path::new("")).to_path_buf();
    let log: RefCell<(Vec<PathBuf>, Vec<Warning>)> = RefCell::default();
    let mut options = tobj::LoadOptions::default();
    options.triangulate = true;
    options.single_index = false;
    options.ignore_points = true;
    options.ignore_lines = true;
    let text = without_vertex_colours(&bytes);
    let mut reader = LineCounter::new(&text);
    let result = tobj::load_obj_buf(&mut reader, &options, |mtl| {
        if !with_materials {
            return Ok(Default::default());
        }
        let file = dir.join(mtl);
        let mut log = log.borrow_mut();
        let loaded = load_mtl(&file, &mut log.1);
        if let Ok((materials, _)) = &loaded {
            let folder = file.parent().unwrap_or(Path::new("")).to_path_buf();
            log.0.extend(std::iter::repeat_n(folder, materials.len()));
        }
        loaded
    });
    let (models, materials) = result.map_err(|e| obj_error(path, e, reader.line()))?;
    let (dirs, warnings) = log.into_inner();
    // A failed MTL file leaves its materials out; the others are in order.
    let materials = materials.unwrap_or_default();
    debug_assert_eq!(
        materials.len(),
        dirs.len(),
        "one folder per loaded material"
    );
    Ok(ObjFile {
        models,
        materials: materials.into_iter().zip(dirs).collect(),
        warnings,
        corners,
    })
}

/// Load an MTL file; on failure, say so in `warnings`.
fn load_mtl(file: &Path, warnings: &mut Vec<Warning>) -> tobj::MTLLoadResult {
    let bytes = match std::fs::read(file) {
        Ok(bytes) => bytes,
        Err(e) => {
            warnings.push(Warning {
                path: file.to_path_buf(),
                message: format!(
                    "cannot read the MTL file ({e}); its materials are replaced by the default"
                ),
            });
            return Err(tobj::LoadError::OpenFileFailed);
        }
    };
    // tobj 4 panics on a colour line with fewer than three numbers: refuse
    // such a file here, with its line, instead of handing it over.
    if let Some(line) = short_colour_line(&bytes) {
        warnings.push(Warning {
            path: file.to_path_buf(),
            message: format!(
                "line {line}: a colour needs three numbers; its materials are replaced by the default"
            ),
        });
        return Err(tobj::LoadError::MaterialParseError);
    }
    let mut reader = LineCounter::new(&bytes);
    let loaded = tobj::load_mtl_buf(&mut reader);
    if let Err(e) = &loaded {
        warnings.push(Warning {
            path: file.to_path_buf(),
            message: format!(
                "line {}: {e}; its materials are replaced by the default",
                reader.line()
            ),
        });
    }
    loaded
}

/// The OBJ file without vertex colours (`v x y z r g b` as `v x y z`),
/// which kdray does not use. tobj 4.0.5 fails a face whose vertices have
/// no colour when earlier `v` lines had one, but only if the face's model
/// ends after those lines, which depends on whether `usemtl` names a loaded
/// material: `load_mesh` failed where `load_scene` loaded (found by the
/// `obj` fuzz target). Lines keep their places, so tobj's line numbers stay
/// right.
fn without_vertex_colours(bytes: &[u8]) -> Cow<'_, [u8]> {
    // tobj reads each line as a string and splits it at any whitespace.
    fn coloured(line: &[u8]) -> Option<Vec<&str>> {
        let text = std::str::from_utf8(line).ok()?;
        let mut words = text.split_whitespace();
        let is_vertex = words.next() == Some("v");
        let position: Vec<&str> = words.by_ref().take(3).collect();
        (is_vertex && position.len() == 3 && words.count() == 3).then_some(position)
    }
    if !bytes
        .split(|&b| b == b'\n')
        .any(|line| coloured(line).is_some())
    {
        return Cow::Borrowed(bytes);
    }
    let mut out = Vec::with_capacity(bytes.len());
    for (i, line) in bytes.split(|&b| b == b'\n').enumerate() {
        if i > 0 {
            out.push(b'\n');
        }
        match coloured(line) {
            Some(position) => out.extend_from_slice(format!("v {}", position.join(" ")).as_bytes()),
            None => out.extend_from_slice(line),
        }
    }
    Cow::Owned(out)
}

/// The first line (1-based) of an MTL file that gives `Ka`, `Kd`, `Ks` or
/// `Ke` fewer than three numbers (found by fuzzing: tobj unwraps there).
fn short_colour_line(bytes: &[u8]) -> Option<usize> {
    let text = String::from_utf8_lossy(bytes);
    text.split('\n')
        .position(|line| {
            let mut words = line.split_whitespace();
            if !matches!(words.next(), Some("Ka" | "Kd" | "Ks" | "Ke")) {
                return false;
            }
            let values: Vec<&str> = words.take(3).collect();
            values.len() < 3
        })
        .map(|i| i + 1)
}

/// The error for a tobj failure, with the line it stopped at when the error
/// is about one line.
fn obj_error(path: &Path, e: tobj::LoadError, line: usize) -> Error {
    use tobj::LoadError as E;
    let line = match e {
        E::FaceVertexOutOfBounds
        | E::FaceTexCoordOutOfBounds
        | E::FaceNormalOutOfBounds
        | E::FaceColorOutOfBounds
        | E::InvalidPolygon
        | E::InvalidLoadOptionConfig
        | E::GenericFailure
        | E::OpenFileFailed => None,
        _ => Some(line),
    };
    let message = match e {
        E::ReadError => "not a text file (invalid UTF-8)".to_owned(),
        other => other.to_string(),
    };
    Error::Parse {
        path: path.to_path_buf(),
        line,
        message,
    }
}

/// What the corners of a face give besides a vertex.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
struct CornerData {
    /// Every corner has a texture coordinate index (`v/vt`).
    uv: bool,
    /// Every corner has a normal index (`v//vn`, `v/vt/vn`).
    normal: bool,
}

/// Check every vertex and face line before tobj sees the file: finite
/// coordinates, faces of at least three vertices, and indices that refer to
/// existing vertices, texture coordinates and normals. tobj finds such faces only when it closes an
/// object, without the line; a truncated file typically ends in one.
///
/// Returns, for each triangle the faces make (a face of `k` corners makes
/// `k - 2`, in file order, which is tobj's order), which data its corners
/// give: tobj fills a missing texture coordinate with a neighbour's.
fn check_faces(path: &Path, bytes: &[u8]) -> Result<Vec<CornerData>, Error> {
    // Totals first: a face may refer forward within the file.
    let mut totals = [0usize; 3];
    for line in bytes.split(|&b| b == b'\n') {
        match line
            .split(|b| b.is_ascii_whitespace())
            .find(|w| !w.is_empty())
        {
            Some(b"v") => totals[0] += 1,
            Some(b"vt") => totals[1] += 1,
            Some(b"vn") => totals[2] += 1,
            _ => {}
        }
    }
    let mut seen = [0usize; 3];
    let mut triangles = Vec::new();
    for (number, line) in bytes.split(|&b| b == b'\n').enumerate() {
        let bad = |message: String| Error::Parse {
            path: path.to_path_buf(),
            line: Some(number + 1),
            message,
        };
        let mut words = line
            .split(|b| b.is_ascii_whitespace())
            .filter(|w| !w.is_empty());
        match words.next() {
            Some(b"v") => {
                seen[0] += 1;
                // NaN and infinities parse; the mesh would reject them
                // without the line. (Unparsable words are tobj's to report.)
                let mut parsed = words
                    .take(3)
                    .filter_map(|w| std::str::from_utf8(w).ok()?.parse::<f32>().ok());
                if let Some(x) = parsed.find(|x| !x.is_finite()) {
                    return Err(bad(format!(
                        "vertex {} has a non-finite coordinate ({x})",
                        seen[0]
                    )));
                }
            }
            Some(b"vt") => seen[1] += 1,
            Some(b"vn") => seen[2] += 1,
            Some(b"f") => {
                let corners: Vec<&[u8]> = words.collect();
                if corners.len() < 3 {
                    return Err(bad(format!(
                        "a face with {} vertices (a face needs at least 3; is the file truncated?)",
                        corners.len()
                    )));
                }
                let mut given = [true; 3];
                for corner in &corners {
                    let mut parts = corner.split(|&b| b == b'/');
                    for (kind, present) in given.iter_mut().enumerate() {
                        let index = parts.next().unwrap_or_default();
                        *present &= !index.is_empty();
                        if index.is_empty() {
                            continue;
                        }
                        // Unparsable indices are tobj's to report.
                        let Some(i) = std::str::from_utf8(index)
                            .ok()
                            .and_then(|s| s.parse::<i64>().ok())
                        else {
                            continue;
                        };
                        let what = ["vertex", "texture coordinate", "normal"][kind];
                        let valid = if i > 0 {
                            i as usize <= totals[kind]
                        } else {
                            i < 0 && i.unsigned_abs() as usize <= seen[kind]
                        };
                        if !valid {
                            return Err(bad(format!(
                                "face refers to {what} {i}, but the file has {} (is it truncated?)",
                                totals[kind]
                            )));
                        }
                    }
                }
                let data = CornerData {
                    uv: given[1],
                    normal: given[2],
                };
                triangles.extend(std::iter::repeat_n(data, corners.len() - 2));
            }
            _ => {}
        }
    }
    Ok(triangles)
}

/// Positions and triangles of all models in one indexed mesh.
fn gather_geometry(models: &[tobj::Model]) -> (Vec<Vec3>, Vec<[u32; 3]>) {
    let mut positions = Vec::new();
    let mut triangles = Vec::new();
    for m in models {
        let base = positions.len() as u32;
        positions.extend(
            m.mesh
                .positions
                .chunks_exact(3)
                .map(|p| Vec3::new(p[0], p[1], p[2])),
        );
        triangles.extend(
            m.mesh
                .indices
                .chunks_exact(3)
                .map(|t| [t[0] + base, t[1] + base, t[2] + base]),
        );
    }
    (positions, triangles)
}

/// A reader over bytes that counts the lines handed out, so that a parse
/// error can name the line it stopped at.
struct LineCounter<'a> {
    rest: &'a [u8],
    newlines: usize,
    /// Whether the last byte handed out ended a line.
    at_line_start: bool,
}

impl<'a> LineCounter<'a> {
    fn new(bytes: &'a [u8]) -> Self {
        LineCounter {
            rest: bytes,
            newlines: 0,
            at_line_start: true,
        }
    }

    /// The 1-based number of the last line handed out.
    fn line(&self) -> usize {
        self.newlines + usize::from(!self.at_line_start)
    }
}

impl Read for LineCounter<'_> {
    fn read(&mut self, buf: &mut [u8]) -> std::io::Result<usize> {
        let n = buf.len().min(self.rest.len());
        buf[..n].copy_from_slice(&self.rest[..n]);
        self.consume(n);
        Ok(n)
    }
}

impl BufRead for LineCounter<'_> {
    fn fill_buf(&mut self) -> std::io::Result<&[u8]> {
        Ok(self.rest)
    }

    fn consume(&mut self, amt: usize) {
        let (taken, rest) = self.rest.split_at(amt.min(self.rest.len()));
        self.newlines += taken.iter().filter(|&&b| b == b'\n').count();
        if let Some(&last) = taken.last() {
            self.at_line_start = last == b'\n';
        }
        self.rest = rest;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn write(name: &str, text: &str) -> PathBuf {
        let dir = std::env::temp_dir().join(format!("kdray-obj-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join(name);
        std::fs::write(&path, text).unwrap();
        path
    }

    #[test]
    fn vertex_colours_on_some_vertices_are_ignored_alike() {
        // Found by the `obj` fuzz target: the face's model ends at `usemtl
        // b` only when material `a` is loaded, before the coloured vertex;
        // otherwise at the end of the file, after it, where tobj 4.0.5
        // wanted colours for the face's vertices too.
        write("colours.mtl", "newmtl a\n");
        let obj = write(
            "colours.obj",
            "mtllib colours.mtl\nv 0 0 0\nv 1 0 0\nv 1 1 0\nusemtl a\nf 1 2 3\nusemtl b\nv 0 1 2 3 4 5\n",
        );
        let mesh = load_mesh(&obj).unwrap();
        let scene = load_scene(&obj).unwrap().scene;
        assert_eq!(mesh.len(), 1);
        assert_eq!(scene.mesh().triangle(0), mesh.triangle(0));
        // Lines keep their numbers: an error after a coloured vertex names
        // its own line.
        let bad = write(
            "colours-bad.obj",
            "v 0 0 0 1 1 1\nv 1 0 0\nv 1 x 0\nf 1 2 3\n",
        );
        let e = load_mesh(&bad).unwrap_err();
        assert!(matches!(e, Error::Parse { line: Some(3), .. }), "{e}");
    }

    #[test]
    fn parse_errors_name_the_line() {
        let p = write("bad-v.obj", "v 0 0 0\nv 1 0 0\nv 1 x 0\nf 1 2 3\n");
        let e = load_mesh(&p).unwrap_err();
        assert!(matches!(e, Error::Parse { line: Some(3), .. }), "{e}");
        let p = write(
            "short-face.obj",
            "v 0 0 0\nv 1 0 0\nv 1 1 0\nf 1 2 3\nf 1 2",
        );
        let e = load_mesh(&p).unwrap_err();
        assert!(matches!(e, Error::Parse { line: Some(5), .. }), "{e}");
        let p = write("nan.obj", "v 0 0 0\nv 1 0 0\nv 1 nan 0\nf 1 2 3\n");
        let e = load_mesh(&p).unwrap_err();
        assert!(matches!(e, Error::Parse { line: Some(3), .. }), "{e}");
        let p = write("out-of-range.obj", "v 0 0 0\nv 1 0 0\nv 1 1 0\nf 1 2 4\n");
        let e = load_mesh(&p).unwrap_err();
        assert!(matches!(e, Error::Parse { line: Some(4), .. }), "{e}");
        assert!(e.to_string().contains("vertex 4"), "{e}");
    }

    #[test]
    fn texture_file_skips_options() {
        assert_eq!(texture_file("wood.png"), "wood.png");
        assert_eq!(texture_file("-s 2 2 1 -bm 0.5 wood.png"), "wood.png");
        assert_eq!(texture_file("my wood.png"), "my wood.png");
    }
}
