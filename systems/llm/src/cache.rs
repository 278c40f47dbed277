//! Persistent response cache in a redb file.
//!
//! Key: SHA-256 of a version tag, the endpoint URL and the exact request body
//! bytes (the API key is never part of either). Value: JSON
//! `{"content", "finish_reason"}`. Writes go through one writer thread that
//! batches them into few transactions; dropping the cache flushes them.

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::mpsc;
use std::sync::{Arc, Mutex, Weak};
use std::thread::JoinHandle;

use redb::{Database, ReadableDatabase, ReadableTable, TableDefinition};
use serde::{Deserialize, Serialize};

const TABLE: TableDefinition<&[u8], &[u8]> = TableDefinition::new("chat_responses_v1");
const KEY_TAG: &[u8] = b"dynaplan_llm/cache/v1\n";

/// A cache key: SHA-256 of the endpoint and the exact request body.
pub(crate) type CacheKey = [u8; 32];

pub(crate) fn cache_key(endpoint: &str, body: &[u8]) -> CacheKey {
    let mut ctx = ring::digest::Context::new(&ring::digest::SHA256);
    ctx.update(KEY_TAG);
    ctx.update(&(endpoint.len() as u64).to_le_bytes());
    ctx.update(endpoint.as_bytes());
    ctx.update(body);
    let digest = ctx.finish();
    let mut key = [0u8; 32];
    key.copy_from_slice(digest.as_ref());
    key
}

#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub(crate) struct CachedReply {
    pub content: String,
    pub finish_reason: Option<String>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub reasoning: Option<String>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub prompt_tokens: Option<u32>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub completion_tokens: Option<u32>,
}

/// Counters of one cache's use since it was opened.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct CacheStats {
    /// Lookups that found a stored reply.
    pub hits: u64,
    /// Lookups that found nothing (or failed to read).
    pub misses: u64,
    /// Replies committed to the file.
    pub writes: u64,
    /// Failed reads or writes (the request itself is unaffected).
    pub errors: u64,
}

#[derive(Default)]
struct Counters {
    hits: AtomicU64,
    misses: AtomicU64,
    writes: AtomicU64,
    errors: AtomicU64,
}

pub(crate) struct ResponseCache {
    path: PathBuf,
    db: Arc<Database>,
    counters: Arc<Counters>,
    tx: Option<mpsc::Sender<(CacheKey, Vec<u8>)>>,
    writer: Option<JoinHandle<()>>,
}

/// Caches open in this process, by canonical path: clients configured with the
/// same file share one open database (redb allows one open handle per file).
static OPEN: Mutex<Option<HashMap<PathBuf, Weak<ResponseCache>>>> = Mutex::new(None);

impl ResponseCache {
    /// Opens (creating if needed) the cache at `path`, or returns the handle
    /// already open in this process.
    pub fn open_shared(path: &Path) -> Result<Arc<Self>, String> {
        if let Some(parent) = path.parent().filter(|p| !p.as_os_str().is_empty()) {
            std::fs::create_dir_all(parent).map_err(|e| e.to_string())?;
        }
        let name = path
            .file_name()
            .ok_or_else(|| format!("cache path {} has no file name", path.display()))?;
        let dir = match path.parent().filter(|p| !p.as_os_str().is_empty()) {
            Some(parent) => parent.canonicalize(),
            None => std::env::current_dir(),
        }
        .map_err(|e| e.to_string())?;
        let canonical = dir.join(name);

        let mut open = OPEN.lock().unwrap_or_else(|e| e.into_inner());
        let open = open.get_or_insert_with(HashMap::new);
        open.retain(|_, weak| weak.strong_count() > 0);
        if let Some(existing) = open.get(&canonical).and_then(Weak::upgrade) {
            return Ok(existing);
        }
        let cache = Arc::new(Self::open(&canonical)?);
        open.insert(canonical, Arc::downgrade(&cache));
        Ok(cache)
    }

    fn open(path: &Path) -> Result<Self, String> {
        let db = Database::create(path).map_err(|e| e.to_string())?;
        let txn = db.begin_write().map_err(|e| e.to_string())?;
        txn.open_table(TABLE).map_err(|e| e.to_string())?;
        txn.commit().map_err(|e| e.to_string())?;
        let db = Arc::new(db);
        let counters = Arc::new(Counters::default());
        let (tx, rx) = mpsc::channel::<(CacheKey, Vec<u8>)>();
        let writer = {
            let db = Arc::clone(&db);
            let counters = Arc::clone(&counters);
            std::thread::Builder::new()
                .name("dynaplan-llm-cache".to_owned())
                .spawn(move || writer_loop(&db, &counters, &rx))
                .map_err(|e| e.to_string())?
        };
        Ok(Self {
            path: path.to_owned(),
            db,
            counters,
            tx: Some(tx),
            writer: Some(writer),
        })
    }

    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Blocking lookup (call from a blocking context).
    pub fn get(&self, key: &CacheKey) -> Option<CachedReply> {
        let found = self.read(key);
        match &found {
            Ok(Some(_)) => self.counters.hits.fetch_add(1, Ordering::Relaxed),
            Ok(None) => self.counters.misses.fetch_add(1, Ordering::Relaxed),
            Err(_) => {
                self.counters.errors.fetch_add(1, Ordering::Relaxed);
                self.counters.misses.fetch_add(1, Ordering::Relaxed)
            }
        };
        found.ok().flatten()
    }

    fn read(&self, key: &CacheKey) -> Result<Option<CachedReply>, String> {
        let txn = self.db.begin_read().map_err(|e| e.to_string())?;
        let table = txn.open_table(TABLE).map_err(|e| e.to_string())?;
        let Some(value) = table.get(key.as_slice()).map_err(|e| e.to_string())? else {
            return Ok(None);
        };
        serde_json::from_slice(value.value())
            .map(Some)
            .map_err(|e| e.to_string())
    }

    /// Queues a reply for the writer thread (non-blocking).
    pub fn put(&self, key: CacheKey, reply: &CachedReply) {
        let bytes = serde_json::to_vec(reply).expect("serialising a cached reply cannot fail");
        if let Some(tx) = &self.tx
            && tx.send((key, bytes)).is_err()
        {
            self.counters.errors.fetch_add(1, Ordering::Relaxed);
        }
    }

    pub fn stats(&self) -> CacheStats {
        CacheStats {
            hits: self.counters.hits.load(Ordering::Relaxed),
            misses: self.counters.misses.load(Ordering::Relaxed),
            writes: self.counters.writes.load(Ordering::Relaxed),
            errors: self.counters.errors.load(Ordering::Relaxed),
        }
    }
}

impl Drop for ResponseCache {
    fn drop(&mut self) {
        // Closing the channel ends the writer after it has committed what is queued.
        drop(self.tx.take());
        if let Some(writer) = self.writer.take() {
            let _ = writer.join();
        }
    }
}

fn writer_loop(db: &Database, counters: &Counters, rx: &mpsc::Receiver<(CacheKey, Vec<u8>)>) {
    while let Ok(first) = rx.recv() {
        let mut batch = vec![first];
        while batch.len() < 1024 {
            match rx.try_recv() {
                Ok(item) => batch.push(item),
                Err(_) => break,
            }
        }
        let n = batch.len() as u64;
        match write_batch(db, &batch) {
            Ok(()) => counters.writes.fetch_add(n, Ordering::Relaxed),
            Err(_) => counters.errors.fetch_add(n, Ordering::Relaxed),
        };
    }
}

fn write_batch(db: &Database, batch: &[(CacheKey, Vec<u8>)]) -> Result<(), redb::Error> {
    let txn = db.begin_write()?;
    {
        let mut table = txn.open_table(TABLE)?;
        for (key, value) in batch {
            table.insert(key.as_slice(), value.as_slice())?;
        }
    }
    txn.commit()?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn key_depends_on_endpoint_and_body() {
        let a = cache_key("http://a/v1/chat/completions", b"{}");
        assert_eq!(a, cache_key("http://a/v1/chat/completions", b"{}"));
        assert_ne!(a, cache_key("http://b/v1/chat/completions", b"{}"));
        assert_ne!(a, cache_key("http://a/v1/chat/completions", b"{ }"));
    }

    #[test]
    fn put_then_reopen_then_get() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("sub/cache.redb");
        let key = cache_key("e", b"body");
        let reply = CachedReply {
            content: "hi".into(),
            finish_reason: Some("stop".into()),
            reasoning: Some("because".into()),
            prompt_tokens: Some(12),
            completion_tokens: None,
        };
        {
            let cache = ResponseCache::open_shared(&path).unwrap();
            assert_eq!(cache.get(&key), None);
            cache.put(key, &reply);
        }
        let cache = ResponseCache::open_shared(&path).unwrap();
        assert_eq!(cache.get(&key), Some(reply));
        assert_eq!(cache.stats().hits, 1);
    }

    #[test]
    fn same_file_is_shared_within_a_process() {
        let dir = tempfile::tempdir().unwrap();
        let a = ResponseCache::open_shared(&dir.path().join("c.redb")).unwrap();
        let b = ResponseCache::open_shared(&dir.path().join("./c.redb")).unwrap();
        assert!(Arc::ptr_eq(&a, &b));
        drop((a, b));
        // Closed when the last handle goes: a fresh open works.
        ResponseCache::open_shared(&dir.path().join("c.redb")).unwrap();
    }
}
