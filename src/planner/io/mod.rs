//! Readers and writers of meshes and point clouds, with unit handling.
//!
//! Every reader takes the whole file as bytes, checks every count against the
//! bytes that are really there before allocating, rejects non-finite
//! coordinates and out-of-range indices, and reports problems as
//! [`Error::Parse`] naming the file and the line or byte offset. Loads convert
//! to mm once, here ([`Units`]).

mod bin;
mod e57;
mod file;
mod folder;
mod folder_check;
mod folder_in_place;
mod folder_lock;
mod folder_names;
mod format;
mod hash;
mod load;
mod obj;
mod pcd;
mod ply;
mod ply_header;
mod stl;
mod stream;
mod stream_grid;
mod units;
mod write;
mod xyz;

pub(crate) use bin::{check_count, check_finite, Bin};
pub use file::{FileInfo, Loaded, Raw};
pub use folder::{check_output_folder, run_id, RunFolder, MANIFEST};
pub use folder_check::resolve as resolve_output_folder;
pub use folder_lock::{lock_output_folder, FolderLock};
pub use folder_names::is_deburr_name;
pub use format::{detect_format, detect_format_noted, sniff, Format};
pub use hash::{modified_utc, pin, sha256_file, FilePin};
pub use load::{cloud_from_bytes, info, load_cloud, load_mesh, mesh_from_bytes, parse_raw};
pub use stream::{
    info_streamed, load_cloud_streamed, stream_cloud_from, stream_cloud_within,
    MEMORY_BUDGET_BYTES, STREAM_ABOVE_POINTS, STREAM_VOXEL_MM,
};
pub use units::{bulk_box, bulk_size, guess_units, scale_mismatch, Units};
pub use write::{
    write_atomic, write_cloud_csv, write_cloud_e57, write_cloud_ply, write_cloud_ply_noted,
    write_mesh_ply, write_mesh_stl,
};
